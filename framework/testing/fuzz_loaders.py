"""Property-based fuzzing of the loaders: every registered plugin's options, the files they name, recorded
configurations and results files (needs ``hypothesis``; :mod:`.fuzzing` does the command lines).

:func:`loaders` lists them by name, built from the registries, so a newly registered plugin is fuzzed by being
registered. Each :class:`Loader` has a strategy of inputs and a function that loads one; the property
(:func:`check`): it returns, or raises one of ``errors`` (an :class:`~immunav.framework.errors.ImmunavError`:
what the command line turns into one line and its exit code), and within a time bound; any other exception,
or a hang, is a failure.
"""

from __future__ import annotations

import dataclasses
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..batch.sim_json import sim_config_from_dict, sim_config_to_dict
from ..batch.store import ResultStore
from ..errors import ImmunavError
from ..nav.behaviours import BEHAVIOUR_SETS
from ..plugins.arbiter import ArbiterContext
from ..plugins.registry import arbiters, scenarios
from ..runner.simulation import SimConfig
from .deadline import Hang, deadline
from .strategies import JUNK, file_documents, hypothesis_strategies, json_documents, mutated_bytes

__all__ = ["Loader", "loaders", "check"]


@dataclass(frozen=True)
class Loader:
    """A named loader: ``load(value, folder)`` for every ``value`` of ``strategy``."""

    name: str
    strategy: Any
    load: Callable[[Any, Path], Any]
    errors: tuple[type[BaseException], ...] = (ImmunavError,)


def check(loader: Loader, value: Any, folder: Path, timeout_s: float = 20.0) -> str:
    """ "ok", "refused" (one of the expected errors), "hang", or "crash: Type: message"."""
    try:
        with deadline(timeout_s):
            loader.load(value, folder)
        return "ok"
    except Hang:
        return "hang"
    except loader.errors:
        return "refused"
    except Exception as exc:
        return f"crash: {type(exc).__name__}: {str(exc)[:200]}"


def _fields(cls: Any) -> dict[str, Any]:
    return {f.name: f for f in dataclasses.fields(cls) if f.init} if dataclasses.is_dataclass(cls) else {}


def _field_values(f: Any, text: bool) -> Any:
    """Values for one option: near its default and of its type most of the time, anything now and then."""
    st = hypothesis_strategies()
    d = f.default if f.default is not dataclasses.MISSING else None
    kind = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", str(f.type))
    if isinstance(d, bool):
        near = st.booleans()
    elif isinstance(d, int):
        near = st.integers(min(0, d - 3), d + 10)
    elif isinstance(d, float):
        near = st.floats(0.0, max(1.0, 3 * abs(d)), allow_nan=False) | st.sampled_from([d, -d, d / 2, 2 * d])
    elif "Literal" in kind:
        near = (
            st.sampled_from([a for a in getattr(f.type, "__args__", ())] or [d])
            if not isinstance(f.type, str)
            else st.just(d)
        )
    else:
        near = st.just(d)
    anything = st.sampled_from([*JUNK, "1e3", "true", "none", None, [], {}, 10**400, -1, 2**63]) | json_documents()
    values = st.one_of(near, near, near, anything)
    if text:
        return values.map(
            lambda v: v if isinstance(v, str) else ("true" if v is True else "false" if v is False else str(v))
        )
    return values


def _options(fields: dict[str, Any], text: bool) -> Any:
    st = hypothesis_strategies()
    if not fields:
        return st.one_of(st.just({}), st.dictionaries(st.sampled_from(["warp", ""]), json_documents(), max_size=1))

    @st.composite
    def build(draw: Any) -> dict[str, Any]:
        names = draw(st.lists(st.sampled_from(sorted(fields)), max_size=4, unique=True))
        out = {n: draw(_field_values(fields[n], text)) for n in names}
        if not draw(st.integers(0, 9)):
            out[draw(st.sampled_from(["warp", "", "Width"]))] = "1"
        return out

    return build()


def _use_arbiter(plugin_id: str) -> Callable[[dict[str, Any]], Any]:
    def use(opts: dict[str, Any]) -> Any:
        arb = arbiters().create(plugin_id, opts)
        refused: BaseException | None = None
        for behaviour_set in BEHAVIOUR_SETS:  # a mapping made for one set is refused by the other
            try:
                arb.setup(ArbiterContext(behaviour_set))
            except ImmunavError as exc:
                refused = exc
                continue
            arb.reset(np.random.default_rng(0))
            return arb
        raise refused or RuntimeError("no behaviour set")

    return use


def _use_scenario(plugin_id: str) -> Callable[[dict[str, Any]], Any]:
    def use(opts: dict[str, Any]) -> Any:
        scen = scenarios().create(plugin_id, opts)
        arena = scen.make_arena(np.random.default_rng(0))
        return scen.starts(arena, np.random.default_rng(1), 1, 0.04)

    return use


def _with_file(field: str, use: Callable[[dict[str, Any]], Any]) -> Callable[[bytes, Path], Any]:
    def load(content: bytes, folder: Path) -> Any:
        with tempfile.NamedTemporaryFile(dir=folder, suffix=".json", delete=False) as fh:
            fh.write(content)
        try:
            return use({field: fh.name})
        finally:
            Path(fh.name).unlink(missing_ok=True)

    return load


def _direct(use: Callable[[dict[str, Any]], Any]) -> Callable[[Any, Path], Any]:
    def load(value: Any, folder: Path) -> Any:
        return use(value)

    return load


def _recorded(value: Any, folder: Path) -> Any:
    """A results row's simulation settings, as ``bench --replay`` reads them."""
    return sim_config_from_dict(value if isinstance(value, dict) else {"x": value})


def _store(content: bytes, folder: Path) -> Any:
    path = folder / f"store-{time.monotonic_ns()}.sqlite"
    path.write_bytes(content)
    try:
        with ResultStore(path, readonly=True) as store:
            return store.rows(), store.failures()
    finally:
        path.unlink(missing_ok=True)


def _scenario_file(content: bytes, folder: Path) -> Any:
    """A scenario file (YAML), as ``--scenario room.yaml`` reads it: loaded, its arena built, one robot placed."""
    path = folder / f"room-{time.monotonic_ns()}.yaml"
    path.write_bytes(content)
    try:
        scen = scenarios().create(str(path))
        arena = scen.make_arena(np.random.default_rng(0))
        return scen.starts(arena, np.random.default_rng(1), 1, 0.06)
    finally:
        path.unlink(missing_ok=True)


def _shipped_scenario_files() -> list[bytes]:
    from importlib import resources

    folder = resources.files("immunav.scenarios").joinpath("files")
    return [f.read_bytes() for f in folder.iterdir() if f.name.endswith(".yaml")]


def loaders(seed_documents: list[Any] | None = None, seed_stores: list[bytes] | None = None) -> dict[str, Loader]:
    """Every loader, by name: each registered arbiter's and scenario's options, as typed on a command line and
    as Python values; the files its string options may name (``seed_documents``: valid documents to mutate,
    e.g. a mapping); recorded simulation settings (a results row's ``config_json``); results files
    (``seed_stores``: the bytes of valid ones, to damage)."""
    st = hypothesis_strategies()
    out: dict[str, Loader] = {}
    for kind, registry, use in (("arbiter", arbiters(), _use_arbiter), ("scenario", scenarios(), _use_scenario)):
        for plugin_id in registry.ids():
            try:
                fields = _fields(getattr(registry.get(plugin_id), "Config", None))
            except Exception:  # a plugin that does not load is reported by `immunav plugins`, not fuzzed
                continue
            fn = use(plugin_id)
            out[f"{kind}:{plugin_id}:options"] = Loader(
                f"{kind}:{plugin_id}:options", _options(fields, True), _direct(fn)
            )
            out[f"{kind}:{plugin_id}:values"] = Loader(
                f"{kind}:{plugin_id}:values", _options(fields, False), _direct(fn)
            )
            for name, f in fields.items():
                if f.type in (str, "str") and f.default == "":  # an option that may name a file
                    out[f"{kind}:{plugin_id}:{name}-file"] = Loader(
                        f"{kind}:{plugin_id}:{name}-file", file_documents(seed_documents), _with_file(name, fn)
                    )
    sim = sim_config_to_dict(SimConfig())
    out["recorded-sim-config"] = Loader("recorded-sim-config", json_documents([sim]), _recorded)
    stores = [st.binary(max_size=512), file_documents()] + ([mutated_bytes(seed_stores)] * 2 if seed_stores else [])
    out["results-file"] = Loader("results-file", st.one_of(*stores), _store)
    yaml_seeds = _shipped_scenario_files()
    rooms = [file_documents()] + ([mutated_bytes(yaml_seeds)] * 3 if yaml_seeds else [])
    out["scenario-file"] = Loader("scenario-file", st.one_of(*rooms), _scenario_file)
    return out
