"""Hypothesis strategies for fuzzing (needs ``hypothesis``): command lines drawn from a registered command's
own parser (:func:`argv_strategy`: each option with values near its declared bounds, plugin ids and
``key=value`` options of the registered plugins, files that are good, broken, huge, deep, not UTF-8, folders,
devices, ... and junk), JSON documents and damaged files (:func:`json_documents`, :func:`file_documents`,
:func:`mutated_bytes`)."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from ..cli import build_parser, commands
from ..plugins.registry import arbiters, scenarios
from ..validation import MAX_SEED

if TYPE_CHECKING:
    from .fuzzing import Harness

__all__ = ["argv_strategy", "json_documents", "file_documents", "mutated_bytes", "hypothesis_strategies", "JUNK"]


def hypothesis_strategies() -> Any:
    """``hypothesis.strategies``, or a clear error when hypothesis (the ``test`` extra) is not installed."""
    try:
        from hypothesis import strategies
    except ImportError:  # pragma: no cover - a test extra
        raise RuntimeError("fuzzing needs hypothesis: pip install 'immunav[test]'") from None
    return strategies


JUNK = ["", " ", "-", "--", "-1", "0", "x", "nan", "inf", "-inf", "1e309", "\udcff", "é", "a=b", "=", ",", ":", "%s"]


def _numbers(kind: str, lo: float | None, hi: float | None, clean: bool = False) -> Any:
    st = hypothesis_strategies()
    edges: list[Any] = [0, 1, -1, 2**63, 2**64, 10**12, MAX_SEED, "1e3", "nan", "inf", "-inf", "1e309", "3.7"]
    for b in (lo, hi):
        if b is not None:
            edges += [b, b - 1, b + 1] if kind == "int" else [b, b * 2 + 1, -b, b / 2]
    lo_v = 0 if lo is None else lo
    hi_v = min(hi if hi is not None else 1000, lo_v + 50)  # small valid values: the work stays bounded
    valid = (
        st.integers(int(lo_v), int(max(lo_v, hi_v)))
        if kind == "int"
        else st.floats(float(lo_v), float(max(lo_v, hi_v)), allow_nan=False).filter(lambda v: v > lo_v or lo_v == 0)
    ).map(str)
    return valid if clean else st.one_of(valid, st.sampled_from([str(e) for e in edges]))


def _plugin_specs(registry: Any, harness: Harness) -> Any:
    """``id[:key=value,...]`` of the registered plugins, their fields' values drawn from the pools."""
    st = hypothesis_strategies()
    ids = registry.ids()
    return st.one_of(
        st.sampled_from(ids + [i.rsplit("-v", 1)[0] for i in ids] + ["nope", "nope-v0", "all", ""]),
        st.tuples(st.sampled_from(ids), st.lists(_option_pair(registry, harness), max_size=3)).map(
            lambda t: t[0] + (":" + ",".join(t[1]) if t[1] else "")
        ),
    )


def _fields(registry: Any) -> list[str]:
    import dataclasses

    names: set[str] = set()
    for plugin_id in registry.ids():
        try:
            names |= {f.name for f in dataclasses.fields(registry.get(plugin_id).Config)}
        except Exception:  # a plugin that does not load: its options are not offered
            continue
    return sorted(names)


def _option_pair(registry: Any, harness: Harness) -> Any:
    st = hypothesis_strategies()
    return st.tuples(st.sampled_from([*_fields(registry), "warp", ""]), _any_value(harness)).map(
        lambda kv: f"{kv[0]}={kv[1]}"
    )


def _any_value(harness: Harness) -> Any:
    st = hypothesis_strategies()
    files = [p for paths in harness.files.values() for p in paths]
    return st.one_of(
        st.sampled_from(["0", "1", "2", "3", "0.5", "true", "false", "none", "hand", "naive", "b", "anywhere"]),
        st.sampled_from(JUNK),
        _numbers("float", 0.0, 10.0),
        st.sampled_from(files),
        st.text(max_size=8),
    )


def _values_for(action: Any, harness: Harness, clean: bool) -> Any:
    """A value for one option: one that fits what it parses (``clean``), or anything at all."""
    st = hypothesis_strategies()
    dest = action.dest
    bounds = getattr(action.type, "bounds", None)
    named = getattr(action.type, "values", None) or action.choices
    if named:
        fitting = st.sampled_from([str(c) for c in named])
    elif bounds:
        fitting = _numbers(bounds[0], bounds[1], bounds[2], clean=clean)
    elif "arbiter" in dest and "opt" not in dest:
        fitting = _plugin_specs(arbiters(), harness)
    elif "scenario" in dest and "opt" not in dest:
        fitting = _plugin_specs(scenarios(), harness)
    elif dest.endswith("arbiter_opt"):
        fitting = _option_pair(arbiters(), harness)
    elif dest.endswith("scenario_opt"):
        fitting = _option_pair(scenarios(), harness)
    elif dest == "db":
        fitting = st.sampled_from([*harness.files.get("sqlite", []), str(harness.workdir / "new.sqlite")])
        if harness.files.get("results"):  # a real results file half the time: the commands that read one run
            fitting = st.one_of(st.sampled_from(harness.files["results"]), fitting)
    elif dest == "trace" and not action.option_strings:  # immunav plot's trace
        fitting = st.sampled_from([*harness.files.get("trace", []), *harness.files.get("json", [])])
    elif dest == "ray_address":
        fitting = st.sampled_from(["auto", "127.0.0.1:1", "ray://127.0.0.1:1", "nohost", "h:x"])
    elif getattr(action.type, "path", False) or getattr(action.type, "__name__", "") in ("Path", "PurePath"):
        fitting = st.one_of(
            st.sampled_from(harness.files.get("any", []) + harness.files.get("json", [])), _fresh_path(harness)
        )
    else:
        fitting = _any_value(harness)
    return fitting if clean else st.one_of(fitting, _any_value(harness))


def _fresh_path(harness: Harness) -> Any:
    """A file name nothing has used yet, in the work folder, with one of the suffixes the commands write."""
    st = hypothesis_strategies()
    suffixes = [".json", ".csv", ".jsonl", ".graphml", ".gexf", ".sqlite", ".png", ".html", ".gif", ""]
    return st.tuples(st.integers(0, 10**9), st.sampled_from(suffixes)).map(
        lambda t: str(harness.workdir / "out" / f"f{t[0]}{t[1]}")
    )


def _tokens(action: Any, harness: Harness, clean: bool) -> Any:
    st = hypothesis_strategies()
    flag = st.sampled_from(action.option_strings)
    nargs = action.nargs
    if nargs == 0:
        return flag.map(lambda f: [f])
    many = nargs in ("+", "*")
    values = st.lists(_values_for(action, harness, clean), min_size=1, max_size=3 if many else 1)
    return st.tuples(flag, values).map(lambda t: [t[0], *t[1]])


def argv_strategy(harness: Harness, command: str, max_options: int = 6) -> Any:
    """Argument vectors for the registered ``command``: its required options most of the time, a few others,
    now and then a junk token."""
    st = hypothesis_strategies()
    sub = _subparser(command)
    actions = [a for a in sub._actions if a.option_strings and a.dest not in ("help", "debug")]
    positional = [a for a in sub._actions if not a.option_strings and a.dest != "help"]
    required = [a for a in actions if a.required]
    optional = [a for a in actions if not a.required]
    if not optional and not required and not positional:
        return st.just([command]) | st.lists(st.sampled_from([*JUNK, "--help"]), max_size=2).map(
            lambda j: [command, *j]
        )
    opts = st.lists(st.sampled_from(optional), max_size=max_options) if optional else st.just([])
    req = (
        st.lists(st.sampled_from(required), min_size=len(required), max_size=len(required)) if required else st.just([])
    )

    @st.composite
    def build(draw: Any) -> list[str]:
        clean = draw(st.booleans())  # half the command lines are well-formed: they run, deep into the code
        chosen = (draw(req) if clean or draw(st.integers(0, 9)) else []) + draw(opts)
        argv = [command]
        for action in positional:  # a command's files (plot's trace, report's results): one value each
            if clean or draw(st.integers(0, 9)):
                argv.append(draw(_values_for(action, harness, clean)))
        for action in chosen:
            argv += draw(_tokens(action, harness, clean or draw(st.integers(0, 3)) > 0))
        if not clean and not draw(st.integers(0, 9)):
            argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from([*JUNK, "--help", "--nope"])))
        return argv

    return build()


def _subparser(command: str) -> Any:
    parser = build_parser(commands())
    for action in parser._actions:
        choices = getattr(action, "choices", None)
        if isinstance(choices, dict) and command in choices:
            return choices[command]
    raise KeyError(f"no command {command!r}")


# ---------------------------------------------------------------------------------------------- documents
def json_documents(seeds: list[Any] | None = None) -> Any:
    """JSON values: random ones, and ``seeds`` (valid documents) with one part replaced by a random value."""
    st = hypothesis_strategies()
    scalars = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**400), 10**400),
        st.floats(allow_nan=False, allow_infinity=False),
        st.text(max_size=20),
    )
    values = st.recursive(
        scalars,
        lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=12), kids, max_size=4),
        max_leaves=20,
    )
    if not seeds:
        return values
    numbers = st.integers(-20, 20) | st.floats(-20, 20, allow_nan=False)
    return st.one_of(
        values,
        st.sampled_from(seeds),
        st.tuples(st.sampled_from(seeds), st.randoms(), numbers).map(
            lambda t: _mutate(t[0], t[1], t[2], numbers_only=True)
        ),
        st.tuples(st.sampled_from(seeds), st.randoms(), values).map(lambda t: _mutate(*t)),
    )


def _mutate(doc: Any, rnd: Any, new: Any, numbers_only: bool = False) -> Any:
    """``doc`` (a copy) with one randomly chosen value (at any depth; a number if ``numbers_only``) replaced by
    ``new``."""
    doc = json.loads(json.dumps(doc))
    paths: list[list[Any]] = []

    def walk(node: Any, path: list[Any]) -> None:
        paths.append(path)
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, [*path, k])
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, [*path, i])

    walk(doc, [])
    if numbers_only:
        paths = [p for p in paths if p and isinstance(_at(doc, p), (int, float)) and not isinstance(_at(doc, p), bool)]
        if not paths:
            return doc
    path = rnd.choice(paths)
    if not path:
        return new
    node = doc
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = new
    return doc


def _at(doc: Any, path: list[Any]) -> Any:
    for k in path:
        doc = doc[k]
    return doc


def mutated_bytes(seeds: list[bytes]) -> Any:
    """``seeds`` (valid files) with a few bytes changed, cut short, or whole."""
    st = hypothesis_strategies()

    def flip(t: tuple[bytes, Any, int]) -> bytes:
        data, rnd, n = bytearray(t[0]), t[1], t[2]
        for _ in range(n):
            if data:
                data[rnd.randrange(len(data))] = rnd.randrange(256)
        return bytes(data)

    seed = st.sampled_from(seeds)
    return st.one_of(
        seed,
        st.tuples(seed, st.randoms(), st.integers(1, 8)).map(flip),
        st.tuples(seed, st.floats(0, 1)).map(lambda t: t[0][: int(len(t[0]) * t[1])]),
    )


def file_documents(seeds: list[Any] | None = None) -> Any:
    """Bytes of a file: JSON of :func:`json_documents`, or broken bytes (not UTF-8, deep, cut short, ...)."""
    st = hypothesis_strategies()
    as_json = json_documents(seeds).map(lambda d: json.dumps(d).encode())
    broken = st.one_of(
        st.binary(max_size=64),
        st.integers(1, 200_000).map(lambda n: b"[" * n + b"]" * n),
        st.integers(1, 10_000).map(lambda n: b'{"a": ' + b"9" * n + b"}"),
        as_json.map(lambda b: b[: max(0, len(b) // 2)]),
        as_json.map(lambda b: b.replace(b"1", b"NaN", 1)),
        as_json.map(lambda b: b"\xff" + b),
    )
    return st.one_of(as_json, as_json, broken)
