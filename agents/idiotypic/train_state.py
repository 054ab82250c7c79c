"""The CMA-ES training's state file (``immunav train --method cma``; ``docs/training.md``): written as JSON after
every generation, atomically, and every field checked before a resumed run uses it (data only: nothing read from
it runs code; ``docs/security.md``). The optimiser itself is not stored: the candidates and scores of every
generation are, and the training replays them (:mod:`.training`)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from immunav.framework import InputError
from immunav.framework.errors import DataError
from immunav.framework.validation import atomic_write, describe, read_json_file

__all__ = [
    "MAX_STATE_BYTES",
    "STATE_FORMAT",
    "STATE_VERSION",
    "TrainError",
    "TrainStateError",
    "completed_generations",
]

STATE_VERSION = 2  # 1: a pickle (never read now: loading a pickle can run code); 2: JSON
STATE_FORMAT = "immunav-train-state"
MAX_STATE_BYTES = 256 * 1024 * 1024


class TrainError(InputError):
    """Settings or a state file that a training run cannot use; the message says why."""


class TrainStateError(TrainError, DataError):
    """A training state file that cannot be used (not JSON, another version, damaged content); exit 2."""


def _save(path: Path, state: dict[str, Any]) -> None:
    """Write the state as JSON (data only: nothing in it runs when read) so that a kill at any moment leaves
    either the old file or the new one, whole. The optimiser is not stored: the candidates and scores of every
    generation are, and :func:`.training._replayed_es` rebuilds it from them."""
    data = {k: v for k, v in state.items() if k != "es"}
    try:
        with atomic_write(path, "w", what="the training state", encoding="utf-8") as fh:
            json.dump(data, fh, allow_nan=False)
    except InputError as exc:
        raise TrainError(str(exc)) from None


_STATE_FIELDS: dict[str, type | tuple[type, ...]] = {
    "format": str,
    "version": int,
    "settings": dict,
    "start": dict,
    "history": list,
    "generations": list,
    "best": (dict, type(None)),
    "x0": list,
}


def _load(path: Path) -> dict[str, Any]:
    """The JSON state at ``path``, its fields checked (a :class:`TrainStateError` names what is wrong)."""
    if not path.exists():
        raise TrainError(f"no training state to resume at {str(path)!r}")
    try:
        state = read_json_file(path, "training state", max_bytes=MAX_STATE_BYTES)
    except InputError as exc:
        raise TrainStateError(
            f"{exc} (a training state is JSON; states of immunav versions that wrote pickles are not read, "
            f"because loading a pickle can run code: start anew)"
        ) from None
    if not isinstance(state, dict):
        raise TrainStateError(f"{str(path)!r} is not a training state: a JSON object was expected")
    if state.get("format") != STATE_FORMAT:
        raise TrainStateError(f"{str(path)!r} is not a training state (format {describe(state.get('format'))})")
    if state.get("version") != STATE_VERSION:
        raise TrainStateError(
            f"{str(path)!r} is a training state of version {describe(state.get('version'))}; "
            f"this immunav reads version {STATE_VERSION}"
        )
    bad = [k for k, kind in _STATE_FIELDS.items() if not isinstance(state.get(k), kind)]
    if bad:
        raise TrainStateError(f"the training state {str(path)!r} lacks or garbles {', '.join(bad)}")
    return state


def _check_generations(path: Path, state: dict[str, Any], settings: Any) -> None:
    """Each stored generation holds ``popsize`` candidates of the right length with finite scores (``settings``:
    the run's :class:`~.training.TrainSettings`)."""
    n, dims = settings.popsize, settings.dimensions
    if len(state["generations"]) != len(state["history"]) or len(state["history"]) > settings.generations:
        raise TrainStateError(
            f"the training state {str(path)!r} holds {len(state['generations'])} generations of candidates "
            f"and {len(state['history'])} of history (of {settings.generations})"
        )
    _check_rows(path, state, dims)
    for g, gen in enumerate(state["generations"]):
        xs, fs = (gen.get("x"), gen.get("f")) if isinstance(gen, dict) else (None, None)
        ok = (
            isinstance(xs, list)
            and isinstance(fs, list)
            and len(xs) == len(fs) == n
            and all(isinstance(x, list) and len(x) == dims for x in xs)
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) for x in xs for v in [*x])
            and all(isinstance(f, (int, float)) and not isinstance(f, bool) for f in fs)
        )
        if not ok:
            raise TrainStateError(
                f"the training state {str(path)!r}: generation {g} is not {n} candidates of {dims} numbers "
                f"with one score each"
            )


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _is_vector(v: Any, dims: int) -> bool:
    return isinstance(v, list) and len(v) == dims and all(_is_number(x) for x in v)


_HISTORY_KEYS = {"generation": int, "evaluations": int, "best": float, "mean": float, "best_so_far": float}


def _check_rows(path: Path, state: dict[str, Any], dims: int) -> None:
    """The history rows, the best candidate and the final choice hold what the search and the report read."""
    where = f"the training state {str(path)!r}"
    for g, row in enumerate(state["history"]):
        if not isinstance(row, dict) or not all(_is_number(row.get(k)) for k in (*_HISTORY_KEYS, "sigma")):
            raise TrainStateError(f"{where}: history[{g}] lacks or garbles {', '.join(_HISTORY_KEYS)} or sigma")
        if not isinstance(row.get("seeds"), list):
            raise TrainStateError(f"{where}: history[{g}].seeds is not a list")
    best = state["best"]
    if (best is None) != (not state["history"]) or (
        best is not None
        and not (
            _is_vector(best.get("vector"), dims)
            and _is_number(best.get("fitness"))
            and isinstance(best.get("generation"), int)
        )
    ):
        raise TrainStateError(f"{where}: best is not a candidate of {dims} numbers with its fitness and generation")
    final = state.get("final")
    if final is not None and not (
        isinstance(final, dict)
        and final.get("pick") in ("start", "best seen", "final mean")
        and isinstance(final.get("scores"), dict)
        and all(_is_number(final["scores"].get(k)) for k in ("start", "best seen", "final mean"))
        and _is_vector(final.get("vector"), dims)
    ):
        raise TrainStateError(f"{where}: final is not a pick among start, best seen and final mean with scores")
    if final is not None and len(state["history"]) != state["settings"].get("generations"):
        raise TrainStateError(f"{where}: a final choice before the last generation")


def completed_generations(state_path: str | Path) -> int:
    """How many generations a saved state holds (0 when there is none)."""
    try:
        return len(_load(Path(state_path))["history"])
    except (TrainError, DataError):
        return 0
