"""What a batch survives, measured: runs whose worker dies or that hang, and what is left after each kind of kill.

    python benchmarks/reliability.py [--seeds 5] [--backends process,ray] [--json]

1. **Faults.** ``immunav bench --arbiters random subsumption fault:mode=die fault:mode=hang --seeds N
   --episode-timeout 3`` with the fault arbiter of ``tests/faults.py`` (installed as a fake distribution): the
   good runs stored of those expected, the failed ones recorded (``failures`` table), the exit code.
2. **Kills.** A long batch (``--seeds 2000``, 2 workers) is sent SIGTERM, SIGINT, SIGHUP or SIGKILL once
   its workers run and a few runs are stored; every process it started is recorded while it runs; then: the
   exit code, how many of those processes are still alive 1 s and 5 s after the signal, whether the caller's
   stdout/stderr pipes were closed by then (no descendant holds them), the runs kept, and its last line.

The numbers go to docs/batch.md ("Measured").
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import signal
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the fault arbiter lives with the tests

FAST = ["--motion", "kinematic", "--time-limit", "30", "--no-progress"]


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "immunav.framework.cli", *args]


def faults_run(backend: str, seeds: int, folder: Path) -> dict[str, Any]:
    import faults

    env = faults.install(folder / "plugins")
    db = folder / f"faults-{backend}.sqlite"
    arbiters = ["random", "subsumption", "fault:mode=die", "fault:mode=hang"]
    t0 = time.perf_counter()
    r = subprocess.run(
        _cli("bench", "--arbiters", *arbiters, "--seeds", str(seeds), "--workers", "2", "--episode-timeout", "3",
             "--backend", backend, "--db", str(db), *FAST),
        capture_output=True, text=True, env=env, timeout=1800,
    )  # fmt: skip
    wall = time.perf_counter() - t0
    con = sqlite3.connect(db)
    stored = con.execute("SELECT count(*) FROM episodes").fetchone()[0]
    failures = dict(con.execute("SELECT arbiter, count(*) FROM failures GROUP BY 1").fetchall())
    con.close()
    return {
        "backend": backend,
        "good_expected": 2 * seeds,
        "good_stored": stored,
        "died_recorded": failures.get("fault-v0:mode=die", 0),
        "hung_recorded": failures.get("fault-v0:mode=hang", 0),
        "faulty_expected": seeds,
        "exit_code": r.returncode,
        "traceback": "Traceback" in r.stderr,
        "wall_s": round(wall, 1),
    }


def _stat(pid: int) -> tuple[int, int] | None:
    from immunav.framework.batch.reaper import _stat as stat

    return stat(pid)


def _alive(recorded: dict[int, int]) -> int:
    return sum(1 for pid, t in recorded.items() if (st := _stat(pid)) is not None and st[1] == t)


def _stored(db: Path) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=1)
        try:
            return con.execute("SELECT count(*) FROM episodes").fetchone()[0]
        finally:
            con.close()
    except sqlite3.Error:
        return 0


def kill_run(backend: str, sig: signal.Signals, folder: Path) -> dict[str, Any]:
    from immunav.framework.batch.reaper import descendants

    db = folder / f"kill-{backend}-{sig.name}.sqlite"
    proc = subprocess.Popen(
        _cli("bench", "--arbiters", "random", "--seeds", "2000", "--workers", "2", "--backend", backend, "--db", str(db),
             *FAST),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True,
    )  # fmt: skip
    recorded: dict[int, int] = {}
    marker = "ray::" if backend == "ray" else "spawn_main"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        recorded.update(descendants(proc.pid))
        running = 0
        for pid in recorded:
            try:
                running += marker in Path(f"/proc/{pid}/cmdline").read_text(errors="replace")
            except OSError:
                pass
        if running >= 2 and _stored(db) >= 3:  # the workers run, and some runs are committed
            break
        time.sleep(0.25)
    recorded.update(descendants(proc.pid))
    closed = threading.Event()

    _err: dict[str, bytes] = {}

    def drain() -> None:  # the pipes reach their end only when no process holds them
        _err["err"] = proc.communicate()[1]
        closed.set()

    os.kill(proc.pid, sig)
    t0 = time.monotonic()
    reader = threading.Thread(target=drain, daemon=True)
    reader.start()
    time.sleep(1.0)
    after_1 = _alive(recorded)
    time.sleep(max(0.0, 5.0 - (time.monotonic() - t0)))
    after_5 = _alive(recorded)
    pipes_closed = closed.wait(timeout=0.1)
    proc.wait(timeout=30)
    for pid, t in recorded.items():  # whatever is left, so the next measurement starts clean
        if (st := _stat(pid)) is not None and st[1] == t:
            os.kill(pid, signal.SIGKILL)
    kept = _stored(db)
    said = (err.decode(errors="replace").strip().splitlines() or [""])[-1] if (err := _err.get("err")) else ""
    return {
        "backend": backend,
        "signal": sig.name,
        "last_line": said[:200],
        "processes_started": len(recorded),
        "alive_after_1s": after_1,
        "alive_after_5s": after_5,
        "pipes_closed_within_5s": pipes_closed,
        "exit_code": proc.returncode,
        "runs_kept": kept,
    }


def run(seeds: int = 5, backends: tuple[str, ...] = ("process", "ray")) -> dict[str, Any]:
    if "ray" in backends and importlib.util.find_spec("ray") is None:
        backends = tuple(b for b in backends if b != "ray")
    with tempfile.TemporaryDirectory(prefix="immunav-reliability-") as tmp:
        folder = Path(tmp)
        out: dict[str, Any] = {"faults": [faults_run(b, seeds, folder) for b in backends], "kills": []}
        for b in backends:
            sigs = [signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGKILL]
            out["kills"] += [kill_run(b, s, folder) for s in sigs]
    return out


def _print(res: dict[str, Any]) -> None:
    from immunav.framework.batch.summary import markdown_table

    print(
        markdown_table(
            ["backend", "good runs stored", "died: recorded", "hung: recorded", "exit", "traceback", "wall s"],
            [
                [f["backend"], f"{f['good_stored']}/{f['good_expected']}", f"{f['died_recorded']}/{f['faulty_expected']}",
                 f"{f['hung_recorded']}/{f['faulty_expected']}", str(f["exit_code"]), str(f["traceback"]), f"{f['wall_s']}"]
                for f in res["faults"]
            ],
        )
    )  # fmt: skip
    print()
    print(
        markdown_table(
            ["backend", "signal", "processes", "alive after 1 s", "alive after 5 s", "pipes closed", "exit", "runs kept"],
            [
                [k["backend"], k["signal"], str(k["processes_started"]), str(k["alive_after_1s"]), str(k["alive_after_5s"]),
                 str(k["pipes_closed_within_5s"]), str(k["exit_code"]), str(k["runs_kept"])]
                for k in res["kills"]
            ],
        )
    )  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=5, help="seeds per arbiter in the faults run (default: 5)")
    ap.add_argument("--backends", default="process,ray", help="comma-separated (default: %(default)s)")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    res = run(a.seeds, tuple(b for b in a.backends.split(",") if b))
    if a.json:
        print(json.dumps(res))
    else:
        _print(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
