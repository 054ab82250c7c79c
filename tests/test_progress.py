"""Progress bars show on a terminal only and never with --json; no command prints PyBullet's banner."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import select
import struct
import subprocess
import sys
import termios
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "immunav.framework.cli"]
RUN = [*CLI, "run", "--episodes", "3", "--time-limit", "1", "--motion", "kinematic"]


def _with_terminal_stderr(argv: list[str], timeout: float = 120.0) -> tuple[int, str, str]:
    """Run ``argv`` with stderr on a pseudo-terminal (where tqdm draws) and stdout piped."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a terminal 100 columns wide
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=slave, stdin=subprocess.DEVNULL, cwd=ROOT)
    os.close(slave)
    err = b""
    while True:
        ready, _, _ = select.select([master], [], [], timeout)
        if not ready:
            proc.kill()
            raise TimeoutError(argv)
        try:
            chunk = os.read(master, 65536)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        err += chunk
    out = proc.stdout.read().decode() if proc.stdout else ""
    os.close(master)
    return proc.wait(timeout), out, err.decode(errors="replace")


def _has_bar(err: str, desc: str) -> bool:
    return f"{desc}:" in err and "%|" in err


def test_run_shows_a_bar_on_a_terminal_and_none_with_json() -> None:
    code, out, err = _with_terminal_stderr(RUN)
    assert code == 0 and _has_bar(err, "run") and len(out.splitlines()) == 4  # 3 rows and the summary
    code, out, err = _with_terminal_stderr([*RUN, "--json"])
    assert code == 0 and not _has_bar(err, "run") and "%|" not in err
    assert [json.loads(line) for line in out.splitlines()][-1]["summary"]["runs"] == 3


def test_no_bar_when_not_on_a_terminal_and_no_banner_anywhere() -> None:
    r = subprocess.run(RUN, capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and r.stderr == ""  # nothing on stderr: no bar, no "pybullet build time"
    assert "pybullet build time" not in r.stdout
    r = subprocess.run([*CLI, "run", "--json", "--time-limit", "1"], capture_output=True, text=True, cwd=ROOT)
    assert r.stderr == "" and json.loads(r.stdout)["time_s"] == 1.0


@pytest.mark.parametrize("module", ["immunav.framework", "immunav.framework.sim.world", "immunav.agents"])
def test_importing_immunav_prints_nothing(module) -> None:
    r = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0 and (r.stdout, r.stderr) == ("", "")


@pytest.mark.slow  # a bench and a benchmark, each a subprocess: ~7 s
def test_bench_and_a_benchmark_draw_no_bar_with_json(tmp_path) -> None:
    db = tmp_path / "b.sqlite"
    bench = [*CLI, "bench", "--arbiters", "random", "--seeds", "2", "--time-limit", "1", "--motion", "kinematic"]
    code, out, err = _with_terminal_stderr([*bench, "--workers", "1", "--db", str(db), "--json"])
    assert code == 0 and "%|" not in err and json.loads(out)["batch"]["stored"] == 2
    script = [sys.executable, str(ROOT / "benchmarks" / "throughput.py"), "--episodes", "1", "--repeats", "2"]
    script += ["--time-limit", "2"]
    code, out, err = _with_terminal_stderr([*script, "--json"])
    assert code == 0 and "%|" not in err and json.loads(out)["repeats"] == 2
    code, out, err = _with_terminal_stderr(script)
    assert code == 0 and _has_bar(err, "throughput")
