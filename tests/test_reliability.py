"""A batch that survives its workers, and nothing left running after a kill (docs/batch.md, "Failures").

Workers that die or hang on purpose come from ``tests/faults.py`` (tasks, and an arbiter ``fault-v0`` installed
as a fake distribution for the subprocesses). The kill tests start ``immunav bench`` with its output on pipes,
record every descendant process while it runs, send the signal, and check that 5 s later none of them is left
and the pipes are closed (no descendant holds the caller's stdout or stderr).
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import faults
import pytest

from immunav.framework.batch import ProcessExecutor
from immunav.framework.batch.reaper import _stat, descendants
from immunav.framework.cli import main

FAST = ["--motion", "kinematic", "--time-limit", "30", "--no-progress"]


def _have_ray() -> bool:
    import importlib.util

    return importlib.util.find_spec("ray") is not None


# ---------------------------------------------------------------------------------------------- the executor
def test_a_task_that_kills_its_worker_fails_alone_and_the_others_are_done():
    items = [("ok", i) for i in range(5)] + [("die", 90)] + [("ok", i) for i in range(5, 9)] + [("kill", 91)]
    with ProcessExecutor(2) as ex:
        outs = {o.item: o for o in ex.imap_unordered(faults.task, items, timeout=30)}
    assert set(outs) == set(items)
    assert {i: o.value for i, o in outs.items() if o.ok} == {("ok", i): 2 * i for i in range(9)}
    assert "worker process died (exit code 3)" in outs[("die", 90)].error
    assert "worker process died (killed by SIGKILL)" in outs[("kill", 91)].error


def test_a_task_over_its_cpu_time_limit_fails_and_the_others_are_done():
    items = [("spin", 1), ("ok", 2), ("hardspin", 3), ("ok", 4), ("raise", 5), ("ok", 6)]
    ex = ProcessExecutor(2)
    ex.grace_s = 1.0  # the parent kills the worker of a task that ignores SIGPROF this long after its limit
    ex.wall_factor = 100.0  # only the CPU-time limit can end these, however busy the machine
    t0 = time.monotonic()
    with ex:
        outs = {o.item: o for o in ex.imap_unordered(faults.task, items, timeout=1.5)}
    assert {i: o.value for i, o in outs.items() if o.ok} == {("ok", 2): 4, ("ok", 4): 8, ("ok", 6): 12}
    assert outs[("spin", 1)].error == "timed out: used 1.5 s of CPU time (the run's limit)"
    assert outs[("hardspin", 3)].error.startswith("timed out: used 1.5 s of CPU time")
    assert outs[("hardspin", 3)].error.endswith("it did not stop: its worker was killed")
    assert outs[("raise", 5)].error == "ValueError: bad 5"
    assert time.monotonic() - t0 < 300  # it ends (no hang); how fast is not the point on a busy machine


def test_a_task_waiting_without_computing_is_stopped_by_the_wall_clock_backstop():
    items = [("hang", 1), ("ok", 2), ("hard", 3), ("ok", 4)]
    ex = ProcessExecutor(2)
    ex.grace_s = 1.0
    ex.wall_factor = 4.0  # 4 x the 0.5 s limit of wall clock, for a task that uses none of its CPU time
    with ex:
        outs = {o.item: o for o in ex.imap_unordered(faults.task, items, timeout=0.5)}
    assert {i: o.value for i, o in outs.items() if o.ok} == {("ok", 2): 4, ("ok", 4): 8}
    for item in (("hang", 1), ("hard", 3)):
        assert outs[item].error.startswith("timed out: still running after 2 s of wall-clock time (4 times")
        assert "which it had not used" in outs[item].error
    assert outs[("hard", 3)].error.endswith("its worker was killed")  # it blocks SIGALRM: only the parent stops it


@pytest.mark.slow  # two CPU hogs on purpose for ~6 s: the other tests beside it would run at half speed
def test_spawning_importing_and_a_busy_machine_never_count_against_a_task():
    """Each worker takes 2.5 s to import the task's module, beside two CPU hogs: the task's 1 s limit (and the
    parent's 0.5 s grace) counts from when its worker starts it, so none of these innocent tasks fails."""
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        import slow_start

        ex = ProcessExecutor(2)
        ex.grace_s = 0.5
        with ex:
            outs = list(ex.imap_unordered(slow_start.quick, range(6), timeout=1.0))
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert [o.error for o in outs if not o.ok] == []
    assert sorted(o.value for o in outs) == [0, 2, 4, 6, 8, 10]


# ---------------------------------------------------------------------------------------------- the batch
def _immunav(*args: str, env: dict[str, str], timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "immunav.framework.cli", *args], capture_output=True, text=True, env=env, timeout=timeout
    )


def _failed_lines(text: str) -> list[str]:
    return sorted(ln.removeprefix("bench: ") for ln in text.splitlines() if ln.startswith(("bench: FAILED", "FAILED")))


@pytest.mark.xdist_group("ray")  # one Ray at a time: several on 2 cores starve each other
@pytest.mark.slow  # waits out a hung run (~16 s) through a whole bench; the executor tests above check each failure quickly
@pytest.mark.parametrize("backend", ["process", "ray"])
def test_a_dying_and_a_hung_run_fail_alone_are_recorded_and_the_batch_goes_on(tmp_path, backend):
    if backend == "ray" and not _have_ray():
        pytest.skip("Ray is not installed")
    env = faults.install(tmp_path / "plugins")
    db = tmp_path / "f.sqlite"
    batch = ["bench", "--arbiters", "random", "fault:mode=die", "fault:mode=hang", "--seeds", "1", "--workers", "2"]
    # 8 s: a good run takes well under 1 s, but a fresh worker (Ray's especially) first imports and loads the
    # compiled kernels, which on a loaded 2-core machine took over 3 s
    args = [*batch, "--episode-timeout", "8", "--backend", backend, "--db", str(db), *FAST]
    r = _immunav(*args, env=env)
    assert r.returncode == 1, r.stderr  # some runs failed
    assert "Traceback" not in r.stderr
    seeds = int(batch[batch.index("--seeds") + 1])
    failed = _failed_lines(r.stderr)
    assert len(failed) == 2 * seeds, r.stderr
    assert all(ln.startswith("FAILED fault-v0:mode=die one-door-v0 seed ") for ln in failed[:seeds]), failed
    assert all(("died" in ln or "Crashed" in ln) for ln in failed[:seeds]), failed
    hung = failed[seeds:]
    assert all(ln.startswith("FAILED fault-v0:mode=hang one-door-v0 seed ") and "timed out" in ln for ln in hung)
    con = sqlite3.connect(db)
    assert con.execute("SELECT arbiter, count(*) FROM episodes GROUP BY 1").fetchall() == [("random-v0", seeds)]
    assert con.execute("SELECT count(*), min(attempts) FROM failures").fetchone() == (2 * seeds, 1)
    con.close()
    s = _immunav("bench", "--summary-only", "--db", str(db), "--json", env=env)  # the report lists them
    assert s.returncode == 0
    out = json.loads(s.stdout)
    assert [g["runs"] for g in out["summary"]] == [seeds]
    assert sorted((f["arbiter"], f["seed"]) for f in out["failed"]) == sorted(
        (f"fault-v0:mode={m}", k) for m in ("die", "hang") for k in range(seeds)
    )


def test_a_plugin_that_raises_in_run_is_one_line_naming_it_and_the_seed_exit_1(tmp_path):
    env = faults.install(tmp_path / "plugins")
    args = ["run", "--arbiter", "fault", "--arbiter-opt", "mode=raise", "--seed", "7", *FAST[:4]]
    r = _immunav(*args, env=env)
    lines = [ln for ln in r.stderr.splitlines() if not ln.startswith("pybullet build")]
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert lines[0].startswith("immunav run: error in plugin faults: seed 7, arbiter fault in scenario one-door-v0:")
    assert "RuntimeError: the fault arbiter raised on purpose" in lines[0] and "--debug" in lines[0]
    debug = _immunav(*args, "--debug", env=env)
    assert debug.returncode == 1 and "Traceback (most recent call last)" in debug.stderr and "faults.py" in debug.stderr


# ---------------------------------------------------------------------------------------------- kills
def _alive(recorded: dict[int, int]) -> list[int]:
    return [pid for pid, t in recorded.items() if (st := _stat(pid)) is not None and st[1] == t]


def _gone_within(recorded: dict[int, int], seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while _alive(recorded) and time.monotonic() < deadline:
        time.sleep(0.1)
    return not _alive(recorded)


def _start_bench(tmp_path: Path, backend: str, start: str = "spawn") -> tuple[subprocess.Popen, dict[int, int]]:
    """A long batch on pipes; returns it once its workers run, with every descendant recorded so far."""
    args = ["bench", "--arbiters", "random", "--seeds", "200", "--workers", "2", "--backend", backend]
    args += ["--start-method", start] if backend == "process" else []
    proc = subprocess.Popen(
        [sys.executable, "-m", "immunav.framework.cli", *args, "--db", str(tmp_path / "k.sqlite"), "--no-progress"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,  # so that cleaning up after a failed test cannot touch pytest
    )
    recorded: dict[int, int] = {}
    deadline = time.monotonic() + 120
    workers = "ray::" if backend == "ray" else ("spawn_main" if start == "spawn" else "forkserver")
    while time.monotonic() < deadline:
        recorded.update(descendants(proc.pid))
        running = sum(workers in Path(f"/proc/{p}/cmdline").read_text(errors="replace") for p in _alive(recorded))
        if running >= 2 and (tmp_path / "k.sqlite").exists():
            break
        time.sleep(0.25)
    time.sleep(2.0)  # the workers are into their first runs
    recorded.update(descendants(proc.pid))
    assert len(recorded) >= 2, recorded
    return proc, recorded


def _cleanup(proc: subprocess.Popen, recorded: dict[int, int]) -> None:
    for pid in [proc.pid, *_alive(recorded)]:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass


@pytest.mark.parametrize(
    "sig, start",
    [(s, "spawn") for s in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP, signal.SIGKILL)]
    + [(signal.SIGKILL, "forkserver")],  # the fork server waits for its workers: they must go by themselves
    ids=lambda v: v.name if isinstance(v, signal.Signals) else v,
)
def test_after_a_signal_nothing_of_the_batch_is_left_and_no_pipe_is_held(tmp_path, sig, start):
    if not Path("/proc").is_dir():
        pytest.skip("needs /proc")
    if sig != signal.SIGKILL and signal.getsignal(sig) == signal.SIG_IGN:
        # under nohup (SIGHUP ignored) the batch inherits the ignore and, as documented, keeps it
        pytest.skip(f"{sig.name} is ignored by this test process (nohup?), so the batch ignores it too")
    proc, recorded = _start_bench(tmp_path, "process", start)
    try:
        os.kill(proc.pid, sig)
        _, err = proc.communicate(timeout=20)  # returns only when nothing holds the pipes any more
        assert _gone_within(recorded, 5.0), [Path(f"/proc/{p}/cmdline").read_text() for p in _alive(recorded)]
    finally:
        _cleanup(proc, recorded)
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
        return
    assert proc.returncode == 128 + sig
    last = err.decode().strip().splitlines()[-1]
    assert last.startswith(f"immunav bench: stopped by {sig.name}: ") and "run the same command again" in last
    assert "Traceback" not in err.decode(), err.decode()  # all of it: a rare thread's traceback, to be read whole


@pytest.mark.xdist_group("ray")  # one Ray at a time: several on 2 cores starve each other
@pytest.mark.slow
def test_a_ray_started_by_the_batch_goes_with_it_when_the_batch_is_killed(tmp_path):
    if not _have_ray() or not Path("/proc").is_dir():
        pytest.skip("needs Ray and /proc")
    proc, recorded = _start_bench(tmp_path, "ray")
    try:
        assert len(recorded) >= 5  # Ray's daemons, agents and workers
        os.kill(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=20)
        assert _gone_within(recorded, 5.0), [Path(f"/proc/{p}/cmdline").read_text() for p in _alive(recorded)]
    finally:
        _cleanup(proc, recorded)


# ---------------------------------------------------------------------------------------------- writes
@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_failing_write_is_one_line_exit_2_before_any_result_is_claimed(tmp_path, capsys, monkeypatch):
    # /dev/full is refused before anything runs (tests/test_outputs_checked.py); here the up-front check is
    # skipped, as for a disk that fills during the run, so that the write itself fails
    import immunav.framework.cli.bench as bench_cli
    import immunav.framework.cli.run as run_cli

    monkeypatch.setattr(run_cli, "check_writable", lambda *a, **k: None)
    monkeypatch.setattr(bench_cli, "check_writable", lambda *a, **k: None)
    full = tmp_path / "full.jsonl"
    full.symlink_to("/dev/full")
    assert main(["run", "--trace", str(full), *FAST[:4]]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""  # the run's result line is not printed
    assert (
        cap.err.strip()
        == f"immunav run: error: cannot write trace file {str(full)!r}: No space left on device; nothing was written"
    )
    db = tmp_path / "r.sqlite"
    assert main(["bench", "--arbiters", "random", "--seeds", "1", "--db", str(db), *FAST]) == 0
    capsys.readouterr()
    csv = tmp_path / "full.csv"
    csv.symlink_to("/dev/full")
    assert main(["bench", "--summary-only", "--db", str(db), "--csv", str(csv)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"immunav bench: error: cannot write CSV file {str(csv)!r}: No space left on device"
