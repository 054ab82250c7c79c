"""The paratope and idiotope mappings, and their file format.

A mapping is two matrices over the 12 antibodies (the behaviours, :class:`~immunav.framework.Behaviour`) and the
9 antigens (:class:`~immunav.framework.Antigen`):

- ``paratope[i, p]``: antibody i's affinity for antigen p (how strongly the antigen stimulates it; negative: the
  antigen inhibits it);
- ``idiotope[j, i]``: how strongly antibody i's paratope recognises antibody j's idiotope. In eq. 2 this
  stimulates i (the recogniser) and suppresses j (the recognised), the latter weighed by k1.

The file is JSON that a person can edit. Two hand-designed mappings ship next to this module, one per behaviour
set (:mod:`immunav.framework.nav.behaviours`): ``primitive_mapping.json`` and ``assisted_mapping.json``::

    {
      "format": "immunav-idiotypic-mapping", "version": 1,
      "description": "free text",
      "behaviours": "primitive",                                               # optional: the set it is for
      "paratope": {"reverse": {"stuck": 6.0, "obstacle_behind": -8.0}, ...},   # antibody -> antigen -> affinity
      "paratope_why": {"reverse": "why these numbers", ...},                  # optional
      "idiotope": [{"recogniser": "turn_left_45", "recognised": "reverse", "affinity": 0.8, "why": "..."}],
      "provenance": {"command": "immunav train ...", ...}                      # optional: how it was made
    }

Names are the lower-case enum names (``turn_left_45``, ``object_centre``). An antibody or antigen left out has
affinity 0; an unknown name, a duplicate idiotope pair, a non-finite number or a field of the wrong type is an
error naming it. A file is read as UTF-8 JSON of at most 16 MiB and 64 levels of nesting
(:func:`immunav.framework.validation.read_json_file`). A mapping
that names its behaviour set is refused by a simulation running the other set; one that does not is taken by both.
"""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import N_ANTIGENS, N_BEHAVIOURS, Antigen, Behaviour
from immunav.framework.validation import InputError, atomic_write, describe, finite_float, read_json_file

__all__ = ["Mapping", "MappingError", "ANTIBODY_NAMES", "ANTIGEN_NAMES", "FORMAT", "default_mapping", "naive_mapping"]

FORMAT = "immunav-idiotypic-mapping"
ANTIBODY_NAMES = tuple(b.name.lower() for b in Behaviour)
ANTIGEN_NAMES = tuple(a.name.lower() for a in Antigen)
_FILES = {"primitive": "primitive_mapping.json", "assisted": "assisted_mapping.json"}


class MappingError(InputError):
    """A mapping file or dict that does not follow the format."""


@dataclass
class Mapping:
    """Paratope (12 × 9) and idiotope (12 × 12) affinities, with the designer's reasons."""

    paratope: np.ndarray
    idiotope: np.ndarray
    description: str = ""
    paratope_why: dict[str, str] = field(default_factory=dict)
    idiotope_why: dict[tuple[str, str], str] = field(default_factory=dict)  # (recogniser, recognised) -> why
    behaviours: str | None = None  # the behaviour set it was designed for; None: any
    provenance: dict[str, Any] | None = None  # how it was made (``immunav train`` writes it), free-form JSON

    def __post_init__(self) -> None:
        self.paratope = np.array(self.paratope, dtype=float)
        self.idiotope = np.array(self.idiotope, dtype=float)
        if self.paratope.shape != (N_BEHAVIOURS, N_ANTIGENS):
            raise MappingError(f"paratope must be {N_BEHAVIOURS} x {N_ANTIGENS}, got {self.paratope.shape}")
        if self.idiotope.shape != (N_BEHAVIOURS, N_BEHAVIOURS):
            raise MappingError(f"idiotope must be {N_BEHAVIOURS} x {N_BEHAVIOURS}, got {self.idiotope.shape}")
        if not (np.isfinite(self.paratope).all() and np.isfinite(self.idiotope).all()):
            raise MappingError("affinities must be finite numbers")

    def copy(self) -> Mapping:
        return Mapping(
            self.paratope.copy(),
            self.idiotope.copy(),
            self.description,
            dict(self.paratope_why),
            dict(self.idiotope_why),
            self.behaviours,
            None if self.provenance is None else dict(self.provenance),
        )

    def require_set(self, behaviour_set: str, name: str = "") -> None:
        """Raise :class:`MappingError` if this mapping names a behaviour set other than ``behaviour_set``."""
        if self.behaviours not in (None, behaviour_set):
            raise MappingError(
                f"the mapping {name or '(given)'!r} is for the {self.behaviours} behaviour set, but the "
                f"simulation runs the {behaviour_set} set; give a mapping for {behaviour_set} (or "
                f"run the simulation with --behaviours {self.behaviours})"
            )

    def without_idiotope(self) -> Mapping:
        """The same paratope with every antibody–antibody affinity 0 (the ablation)."""
        m = self.copy()
        m.idiotope[:] = 0.0
        m.idiotope_why = {}
        return m

    # ------------------------------------------------------------------ the file format
    def to_dict(self) -> dict[str, Any]:
        para = {
            ab: {ag: _num(self.paratope[i, p]) for p, ag in enumerate(ANTIGEN_NAMES) if self.paratope[i, p]}
            for i, ab in enumerate(ANTIBODY_NAMES)
        }
        idio = []
        for j, i in zip(*np.nonzero(self.idiotope)):
            rec, red = ANTIBODY_NAMES[i], ANTIBODY_NAMES[j]
            entry = {"recogniser": rec, "recognised": red, "affinity": _num(self.idiotope[j, i])}
            if (rec, red) in self.idiotope_why:
                entry["why"] = self.idiotope_why[(rec, red)]
            idio.append(entry)
        out: dict[str, Any] = {"format": FORMAT, "version": 1, "description": self.description}
        if self.behaviours is not None:
            out["behaviours"] = self.behaviours
        out["paratope"] = para
        if self.paratope_why:
            out["paratope_why"] = dict(self.paratope_why)
        out["idiotope"] = idio
        if self.provenance is not None:
            out["provenance"] = self.provenance
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "mapping") -> Mapping:
        if not isinstance(data, dict):
            raise MappingError(f"{source}: expected a JSON object, got {_kind(data)}")
        if data.get("format") != FORMAT:
            raise MappingError(f"{source}: 'format' must be {FORMAT!r}, got {describe(data.get('format'))}")
        version = data.get("version", 1)
        if isinstance(version, bool) or version != 1:
            raise MappingError(f"{source}: unsupported version {describe(version)} (this reader knows 1)")
        allowed = {
            "format",
            "version",
            "description",
            "behaviours",
            "paratope",
            "paratope_why",
            "idiotope",
            "provenance",
        }
        extra = sorted(set(data) - allowed)
        if extra:
            raise MappingError(
                f"{source}: unknown key(s) {describe(', '.join(extra), 200)}; allowed: {', '.join(sorted(allowed))}"
            )
        para = _paratope(data.get("paratope", {}), source)
        idio, why = _idiotope(data.get("idiotope", []), source)
        sets = tuple(_FILES)
        behaviours = data.get("behaviours")
        if behaviours is not None and (not isinstance(behaviours, str) or behaviours not in sets):
            raise MappingError(f"{source}: 'behaviours' must be one of {', '.join(sets)}, got {describe(behaviours)}")
        provenance = data.get("provenance")
        if provenance is not None and not isinstance(provenance, dict):
            raise MappingError(f"{source}: 'provenance' must be a JSON object, got {_kind(provenance)}")
        p_why = data.get("paratope_why", {})
        if not isinstance(p_why, dict):
            raise MappingError(f"{source}: 'paratope_why' must map antibody names to text, got {_kind(p_why)}")
        for ab, text in p_why.items():
            _index(ab, ANTIBODY_NAMES, "antibody", source)
            _text(text, f"paratope_why[{ab!r}]", source)
        return cls(
            para,
            idio,
            _text(data.get("description", ""), "'description'", source),
            dict(p_why),
            {k: v for k, v in why.items() if v},
            behaviours,
            provenance,
        )

    def save(self, path: str | Path) -> None:
        """Write the mapping as JSON, whole or not at all (a failure is an ``InputError`` naming the file)."""
        with atomic_write(Path(path), "w", what="mapping file") as fh:
            fh.write(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Mapping:
        try:
            data = read_json_file(path, "mapping file")
        except MappingError:
            raise
        except InputError as exc:
            raise MappingError(str(exc)) from None
        return cls.from_dict(data, str(path))


def default_mapping(behaviour_set: str = "primitive") -> Mapping:
    """The hand-designed mapping shipped with the package for ``behaviour_set`` (``primitive_mapping.json`` or
    ``assisted_mapping.json``)."""
    if behaviour_set not in _FILES:
        raise MappingError(f"no mapping for behaviour set {behaviour_set!r}; valid: {', '.join(_FILES)}")
    return _shipped(behaviour_set).copy()


@functools.cache
def _shipped(behaviour_set: str) -> Mapping:
    """The shipped file of ``behaviour_set``, parsed once per process (an arbiter is built for every job)."""
    name = _FILES[behaviour_set]
    return Mapping.from_dict(json.loads(resources.files(__package__).joinpath(name).read_text()), name)


def naive_mapping(seed: int = 0, scale: float = 0.1) -> Mapping:
    """A mapping that knows nothing: paratope affinities drawn uniformly from [0, ``scale``) by ``seed``, no
    idiotope. (All-equal affinities would tie every antibody and the first, reverse, would win forever; small
    random ones break the ties without saying which behaviour suits which situation.) For any behaviour set."""
    if not scale > 0:
        raise MappingError(f"naive mapping scale must be > 0, got {scale!r}")
    rng = np.random.default_rng(seed)
    return Mapping(
        rng.uniform(0.0, scale, (N_BEHAVIOURS, N_ANTIGENS)),
        np.zeros((N_BEHAVIOURS, N_BEHAVIOURS)),
        f"naive: uniform [0, {scale}) paratope affinities from seed {seed}, no idiotope",
    )


def _paratope(p_data: Any, source: str) -> np.ndarray:
    """The paratope matrix (antibody x antigen) of a mapping file's ``paratope`` object, checked."""
    para = np.zeros((N_BEHAVIOURS, N_ANTIGENS))
    if not isinstance(p_data, dict):
        raise MappingError(
            f"{source}: 'paratope' must map antibody names to {{antigen: affinity}}, got {_kind(p_data)}"
        )
    for ab, row in p_data.items():
        i = _index(ab, ANTIBODY_NAMES, "antibody", source)
        if not isinstance(row, dict):
            raise MappingError(f"{source}: paratope[{ab!r}] must map antigen names to affinities, got {_kind(row)}")
        for ag, v in row.items():
            para[i, _index(ag, ANTIGEN_NAMES, "antigen", source)] = _finite(v, f"paratope[{ab!r}][{ag!r}]", source)
    return para


def _idiotope(entries: Any, source: str) -> tuple[np.ndarray, dict[tuple[str, str], str]]:
    """The idiotope matrix of a mapping file's ``idiotope`` list, and each pair's reason, checked."""
    idio = np.zeros((N_BEHAVIOURS, N_BEHAVIOURS))
    why: dict[tuple[str, str], str] = {}
    if not isinstance(entries, list):
        raise MappingError(
            f"{source}: 'idiotope' must be a list of {{recogniser, recognised, affinity}}, got {_kind(entries)}"
        )
    for n, e in enumerate(entries):
        if not isinstance(e, dict) or not {"recogniser", "recognised", "affinity"} <= set(e):
            raise MappingError(f"{source}: idiotope entry {n} needs 'recogniser', 'recognised' and 'affinity'")
        unknown = sorted(set(e) - {"recogniser", "recognised", "affinity", "why"})
        if unknown:
            raise MappingError(f"{source}: idiotope entry {n} has unknown key(s) {describe(', '.join(unknown), 200)}")
        i = _index(e["recogniser"], ANTIBODY_NAMES, "antibody", source)
        j = _index(e["recognised"], ANTIBODY_NAMES, "antibody", source)
        pair = (ANTIBODY_NAMES[i], ANTIBODY_NAMES[j])
        if pair in why or idio[j, i]:
            raise MappingError(f"{source}: idiotope pair {pair[0]!r} -> {pair[1]!r} given twice")
        idio[j, i] = _finite(e["affinity"], f"idiotope entry {n}", source)
        why[pair] = _text(e.get("why", ""), f"idiotope entry {n} 'why'", source)
    return idio, why


def _index(name: Any, names: tuple[str, ...], kind: str, source: str) -> int:
    if isinstance(name, str) and name in names:
        return names.index(name)
    raise MappingError(f"{source}: unknown {kind} {describe(name)}; valid: {', '.join(names)}")


def _finite(v: Any, where: str, source: str) -> float:
    if not isinstance(v, (int, float)):  # not a numeric string either: the file holds numbers
        raise MappingError(f"{source}: {where} must be a finite number, got {describe(v)}")
    try:
        return finite_float(v, where)
    except InputError as exc:
        raise MappingError(f"{source}: {exc}") from None


def _text(v: Any, where: str, source: str) -> str:
    if not isinstance(v, str):
        raise MappingError(f"{source}: {where} must be text (a JSON string), got {_kind(v)}")
    return v


def _kind(v: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null"}.get(
        type(v), f"a number ({describe(v)})" if isinstance(v, (int, float)) else type(v).__name__
    )


def _num(v: float) -> float | int:
    v = float(v)
    return int(v) if v.is_integer() else round(v, 6)
