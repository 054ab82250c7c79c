"""Property-based fuzzing of every ``immunav`` command (needs ``hypothesis``): the harness that runs them.

A check that ships with the package, so a third-party command is fuzzed by being registered:
:func:`~.strategies.argv_strategy` draws argument vectors for a registered command from its own parser,
:meth:`Harness.invoke` runs one in this process and classifies how it ended. The property: exit code 0 or 2,
or 1 with a line naming a plugin or the ``FAILED`` runs; no ``Traceback`` in the output; done within
``timeout_s``.

So that a few hundred invocations take seconds, the harness bounds the *work*, not the checks: it calls
:func:`immunav.framework.cli.main` with :class:`~immunav.framework.runner.limits.WorkLimits` (at most
``sim_cap_s`` simulated seconds per cycle and two cycles, the run after ``max_runs`` cuts the invocation short,
counted as done, batch tasks in this process). Everything before the first step (parsing, plugin options,
files, planning, the store) runs as it does for a user. A hang is detected with ``SIGALRM``
(:mod:`.deadline`), so call from the main thread.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import sqlite3
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..cli import main
from ..runner.limits import LimitReached, WorkLimits
from .deadline import Hang, deadline

__all__ = ["Harness", "Invocation"]

_ACCEPTED = {0: "ok", 2: "usage"}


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
    @property
    def limits(self) -> WorkLimits:
        """The caps of every invocation: short cycles, two of them, ``max_runs`` runs, tasks in this process."""
        return WorkLimits(
            cycle_s=self.sim_cap_s, cycles=2, budget_s=2 * self.sim_cap_s, runs=self.max_runs, in_process=True
        )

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
        t0 = time.perf_counter()
        try:
            os.chdir(self.workdir)
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), deadline(self.timeout_s):
                try:
                    code = main(list(argv), limits=self.limits)
                except SystemExit as exc:  # argparse: --help (0) or a malformed command line (2)
                    code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        except Hang:
            outcome = "hang"
        except LimitReached:
            outcome = "capped"
        except BaseException as exc:  # what escaped main(): a traceback for a user
            import traceback

            err.write("".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
            outcome = "traceback"
        finally:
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
