"""Property-based fuzzing of every ``immunav`` command and of the loaders behind them (needs ``hypothesis``).

A conformance check that ships with the package, so a third-party command is fuzzed by being registered:
:func:`argv_strategy` draws argument vectors for a registered command from its own parser (each option with
values near its declared bounds, plugin ids and ``key=value`` options of the registered plugins, files that are
good, broken, huge, deep, not UTF-8, folders, devices, ... and junk), :meth:`Harness.invoke` runs one in this
process and classifies how it ended. The property: exit code 0 or 2, or 1 with a line naming a plugin or the
``FAILED`` runs; no ``Traceback`` in the output; done within ``timeout_s``.

So that a few hundred invocations take seconds, the harness bounds the *work*, not the checks: every
:class:`~immunav.framework.runner.simulation.Simulation` is built with at most ``sim_cap_s`` simulated seconds
per cycle and two cycles, after ``max_runs`` runs an invocation is cut short (counted as done), and the batch
executors run their tasks in this process. Everything before the first step (parsing, plugin options, files,
planning, the store) runs as it does for a user. A hang is detected with ``SIGALRM``, so call from the main
thread.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import math
import os
import signal
import sqlite3
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..batch import executor as _executor
from ..plugins.registry import PluginError, arbiters, scenarios
from ..plugins.scenario import ScenarioError
from ..runner.simulation import SimConfig, Simulation
from ..validation import MAX_SEED, InputError
from . import build_parser, commands, main

__all__ = [
    "Harness",
    "Invocation",
    "argv_strategy",
    "json_documents",
    "file_documents",
    "mutated_bytes",
    "LOADER_ERRORS",
]

LOADER_ERRORS = (InputError, PluginError, ScenarioError)  # what a loader may raise for bad input
_ACCEPTED = {0: "ok", 2: "usage"}


class _Hang(BaseException):
    pass


class _Enough(BaseException):
    """Raised at the run after ``max_runs``: the invocation has shown what it does."""


@dataclass
class Invocation:
    """How one command line ended."""

    argv: list[str]
    code: int | None
    out: str
    err: str
    seconds: float
    outcome: str  # ok, usage, plugin, failed-runs, capped | traceback, hang, internal, wrong-code

    @property
    def acceptable(self) -> bool:
        return self.outcome in ("ok", "usage", "plugin", "failed-runs", "capped")

    def describe(self) -> str:
        tail = (self.err.strip().splitlines() or [""])[-1][:300]
        return f"{self.outcome} (exit {self.code}, {self.seconds:.1f} s): immunav {' '.join(self.argv)!r}\n  {tail}"


class _Serial(_executor.Executor):
    """Runs each task at once in this process (the fuzzed commands' executor)."""

    name = "process"

    def __init__(self, workers: int | None = None, *args: Any, ray_address: str | None = None, **kw: Any) -> None:
        if ray_address:
            _executor._check_reachable(ray_address, timeout_s=1.0)
        self.workers = 1

    def _submit(self, fn: Callable[[Any], Any], item: Any) -> Future:
        inner = fn.args[0] if hasattr(fn, "args") and fn.args else fn  # without the SIGALRM of ``_call``
        fut: Future = Future()
        try:
            fut.set_result(inner(item))
        except Exception as exc:
            fut.set_exception(exc)
        return fut

    def _wait(self, handles: list[Any], timeout: float) -> list[Any]:
        return handles

    def _result(self, handle: Any) -> tuple[Any, str | None, bool]:
        exc = handle.exception()
        return (None, f"{type(exc).__name__}: {exc}", False) if exc else (handle.result(), None, False)

    def _cancel(self, handle: Any) -> None:
        pass


def _make_serial(backend: str = "process", workers: int | None = None, **kw: Any) -> _Serial:
    if backend not in ("process", "ray"):
        raise ValueError(f"unknown backend {backend!r}; choose process or ray")
    return _Serial(workers, ray_address=kw.get("ray_address"))


class _StderrNow(logging.StreamHandler):
    """A log handler writing to whatever ``sys.stderr`` is at the time (so the harness captures it)."""

    @property
    def stream(self) -> Any:
        return sys.stderr

    @stream.setter
    def stream(self, value: Any) -> None:
        pass


@dataclass
class Harness:
    """Runs command lines in-process under bounded work, in ``workdir`` (files are made there)."""

    workdir: Path
    timeout_s: float = 20.0
    sim_cap_s: float = 2.0
    max_runs: int = 3
    files: dict[str, list[str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.workdir = Path(self.workdir)
        self.workdir.mkdir(parents=True, exist_ok=True)
        if not self.files:
            self.files = self._make_files()

    # ------------------------------------------------------------------ files
    def add_file(self, kind: str, name: str, content: bytes) -> str:
        """Another fixture file (``kind``: "json", "sqlite", ...) the strategies may pass as a path."""
        path = self.workdir / "files" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
        self.files.setdefault(kind, []).append(str(path))
        return str(path)

    def _make_files(self) -> dict[str, list[str]]:
        d = self.workdir / "files"
        d.mkdir(parents=True, exist_ok=True)
        (d / "folder.json").mkdir(exist_ok=True)
        (self.workdir / "out").mkdir(exist_ok=True)
        docs = {
            "empty.json": b"",
            "not-utf8.json": b'{"format": "\xff\xfe"}',
            "deep.json": b"[" * 100_000 + b"]" * 100_000,
            "big-int.json": b'{"a": ' + b"9" * 400 + b"}",
            "huge-int.json": b'{"a": ' + b"9" * 5000 + b"}",
            "nan.json": b'{"a": NaN, "b": Infinity}',
            "list.json": b"[1, 2, 3]",
            "number.json": b"12",
            "text.json": b'"hello"',
            "object.json": b'{"format": 1, "paratope": [], "paratope_why": 3}',
            "truncated.json": b'{"a": [1, 2',
            "bom.json": b'\xef\xbb\xbf{"a": 1}',
            "binary.sqlite": os.urandom(256),
            "text.sqlite": b"not a database at all " * 50,
        }
        out: dict[str, list[str]] = {"json": [], "sqlite": [], "any": []}
        for name, content in docs.items():
            (d / name).write_bytes(content)
            out["sqlite" if name.endswith(".sqlite") else "json"].append(str(d / name))
        foreign = d / "foreign.sqlite"
        if not foreign.exists():
            con = sqlite3.connect(foreign)
            con.execute("CREATE TABLE runs (x)")
            con.commit()
            con.close()
        devices = {
            "null.csv": "/dev/null",
            "full.csv": "/dev/full",
            "full.jsonl": "/dev/full",
            "full.graphml": "/dev/full",
            "full.json": "/dev/full",
            "zero.json": "/dev/zero",
            "null.json": "/dev/null",
        }
        for name, target in devices.items():  # devices behind names in the work folder: nothing lands in /dev
            if not (d / name).is_symlink() and os.path.exists(target):
                (d / name).symlink_to(target)
        out["sqlite"] += [str(foreign), str(d / "missing.sqlite"), str(d / "folder.json")]
        out["json"] += [str(d / n) for n in ("folder.json", "missing.json", "zero.json", "null.json")]
        out["any"] = [str(d / n) for n in devices] + [
            str(d / "folder.json"),
            str(d / "no" / "such" / "dir" / "x"),
            str(d / "out.csv"),
            str(d / "out.jsonl"),
            str(d / "out.graphml"),
            str(d / "out.gexf"),
            str(d / "out.json"),
            str(d / "out.html"),
            str(d / "plots"),
            "relative.csv",
        ]
        return out

    def make_results_db(self, argv: list[str]) -> str:
        """A results file filled by ``immunav bench`` (under the harness's caps), offered as a fixture."""
        path = self.workdir / "files" / "results.sqlite"
        if not path.exists():
            inv = self.invoke(["bench", *argv, "--db", str(path), "--no-progress"])
            if inv.code not in (0, None):
                raise RuntimeError(f"could not make the results fixture: {inv.describe()}")
        self.files.setdefault("sqlite", []).append(str(path))
        self.files.setdefault("results", []).append(str(path))
        return str(path)

    def make_trace(self, argv: list[str]) -> str:
        """A trace written by ``immunav run --trace`` (under the harness's caps), offered as a fixture."""
        path = self.workdir / "files" / "trace.jsonl"
        if not path.exists():
            inv = self.invoke(["run", *argv, "--trace", str(path)])
            if inv.code not in (0, None):
                raise RuntimeError(f"could not make the trace fixture: {inv.describe()}")
        self.files.setdefault("trace", []).append(str(path))
        return str(path)

    # ------------------------------------------------------------------ running
    @contextlib.contextmanager
    def capped(self) -> Iterator[None]:
        """Bounded work: capped simulations, at most ``max_runs`` runs, tasks in this process."""
        runs = [0]
        orig_init, orig_reset = Simulation.__init__, Simulation.reset
        cap = self.sim_cap_s

        def init(sim: Simulation, scenario: Any, n_robots: int = 1, config: SimConfig | None = None) -> None:
            cfg = config or SimConfig()
            cfg = replace(
                cfg,
                time_limit=min(cfg.time_limit or math.inf, cap),
                cycles=min(cfg.cycles, 2) if cfg.cycles else (None if cfg.budget_s else 1),
                budget_s=min(cfg.budget_s, 2 * cap) if cfg.budget_s else None,
            )
            orig_init(sim, scenario, n_robots, cfg)

        def reset(sim: Simulation, seed: int) -> Any:
            runs[0] += 1
            if runs[0] > self.max_runs:
                raise _Enough()
            return orig_reset(sim, seed)

        patched = _patch_everywhere(
            {
                id(_executor.make_executor): _make_serial,
                id(_executor.ProcessExecutor): _Serial,
                id(_executor.RayExecutor): _Serial,
            }
        )
        Simulation.__init__ = init  # type: ignore[method-assign, assignment]
        Simulation.reset = reset  # type: ignore[method-assign, assignment]
        try:
            yield
        finally:
            Simulation.__init__ = orig_init  # type: ignore[method-assign]
            Simulation.reset = orig_reset  # type: ignore[method-assign]
            for module, name, value in patched:
                setattr(module, name, value)

    def invoke(self, argv: list[str]) -> Invocation:
        """Run ``immunav *argv`` in this process; never raises (but for what a test harness must see)."""
        out, err = io.StringIO(), io.StringIO()
        code: int | None = None
        outcome = ""
        root = logging.getLogger()
        handler = None
        if not root.handlers:
            handler = _StderrNow()
            root.addHandler(handler)
        cwd = os.getcwd()
        previous = signal.signal(signal.SIGALRM, _on_alarm)
        t0 = time.perf_counter()
        try:
            os.chdir(self.workdir)
            with self.capped(), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                signal.setitimer(signal.ITIMER_REAL, self.timeout_s)
                try:
                    code = main(list(argv))
                except SystemExit as exc:  # argparse: --help (0) or a malformed command line (2)
                    code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
                finally:
                    signal.setitimer(signal.ITIMER_REAL, 0)
        except _Hang:
            outcome = "hang"
        except _Enough:
            outcome = "capped"
        except BaseException as exc:  # what escaped main(): a traceback for a user
            import traceback

            err.write("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
            outcome = "traceback"
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, previous)
            os.chdir(cwd)
            if handler is not None:
                root.removeHandler(handler)
        seconds = time.perf_counter() - t0
        o, e = out.getvalue(), err.getvalue()
        if not outcome:
            outcome = _classify(code, o, e)
        elif outcome == "capped" and "Traceback (most recent call last)" in o + e:
            outcome = "traceback"
        return Invocation(list(argv), code, o, e, seconds, outcome)


def _classify(code: int | None, out: str, err: str) -> str:
    if "Traceback (most recent call last)" in out + err:
        return "traceback"
    if code in _ACCEPTED:
        return _ACCEPTED[code]
    if code == 1:
        if "error in plugin" in err:
            return "plugin"
        if "FAILED" in err or "FAILED" in out or "DIFFERENT" in out:
            return "failed-runs"
    if code == 70 or "internal error" in err:
        return "internal"
    return "wrong-code"


def _on_alarm(signum: int, frame: object) -> None:
    raise _Hang()


def _patch_everywhere(replacements: dict[int, Any]) -> list[tuple[Any, str, Any]]:
    """Replace, in every loaded module, each attribute that *is* one of the originals (``id`` -> new)."""
    done = []
    for module in list(sys.modules.values()):
        namespace = getattr(module, "__dict__", None)
        if not namespace or not str(getattr(module, "__name__", "")).startswith(("immunav", "__main__")):
            continue
        for name, value in list(namespace.items()):
            new = replacements.get(id(value))
            if new is not None:
                done.append((module, name, value))
                setattr(module, name, new)
    return done


# ---------------------------------------------------------------------------------------------- strategies
def _st() -> Any:
    try:
        from hypothesis import strategies
    except ImportError:  # pragma: no cover - a test extra
        raise RuntimeError("fuzzing needs hypothesis: pip install 'immunav[test]'") from None
    return strategies


_JUNK = ["", " ", "-", "--", "-1", "0", "x", "nan", "inf", "-inf", "1e309", "\udcff", "é", "a=b", "=", ",", ":", "%s"]


def _numbers(kind: str, lo: float | None, hi: float | None, clean: bool = False) -> Any:
    st = _st()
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
    st = _st()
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
    st = _st()
    return st.tuples(st.sampled_from([*_fields(registry), "warp", ""]), _any_value(harness)).map(
        lambda kv: f"{kv[0]}={kv[1]}"
    )


def _any_value(harness: Harness) -> Any:
    st = _st()
    files = [p for paths in harness.files.values() for p in paths]
    return st.one_of(
        st.sampled_from(["0", "1", "2", "3", "0.5", "true", "false", "none", "hand", "naive", "b", "anywhere"]),
        st.sampled_from(_JUNK),
        _numbers("float", 0.0, 10.0),
        st.sampled_from(files),
        st.text(max_size=8),
    )


def _values_for(action: Any, harness: Harness, clean: bool) -> Any:
    """A value for one option: one that fits what it parses (``clean``), or anything at all."""
    st = _st()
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
    st = _st()
    suffixes = [".json", ".csv", ".jsonl", ".graphml", ".gexf", ".sqlite", ".png", ".html", ".gif", ""]
    return st.tuples(st.integers(0, 10**9), st.sampled_from(suffixes)).map(
        lambda t: str(harness.workdir / "out" / f"f{t[0]}{t[1]}")
    )


def _tokens(action: Any, harness: Harness, clean: bool) -> Any:
    st = _st()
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
    st = _st()
    sub = _subparser(command)
    actions = [a for a in sub._actions if a.option_strings and a.dest not in ("help", "debug")]
    positional = [a for a in sub._actions if not a.option_strings and a.dest != "help"]
    required = [a for a in actions if a.required]
    optional = [a for a in actions if not a.required]
    if not optional and not required and not positional:
        return st.just([command]) | st.lists(st.sampled_from([*_JUNK, "--help"]), max_size=2).map(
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
            argv.insert(draw(st.integers(1, len(argv))), draw(st.sampled_from([*_JUNK, "--help", "--nope"])))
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
    st = _st()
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
    st = _st()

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
    st = _st()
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
