"""The third-party example, examples/wall_follower, proven end to end: installed as its own distribution, found
through the entry point, run by ``immunav run --arbiter wall-follower``."""

from __future__ import annotations

import importlib.metadata as md
import importlib.util
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "wall_follower"
installed = pytest.mark.skipif(
    importlib.util.find_spec("immunav_wall_follower") is None,
    reason=f"the example plugin is not installed (pip install {EXAMPLE}; .ci/run does this)",
)


def test_example_declares_its_entry_point():
    meta = tomllib.loads((EXAMPLE / "pyproject.toml").read_text())
    assert meta["project"]["entry-points"]["immunav.arbiters"] == {
        "wall-follower-v0": "immunav_wall_follower:WallFollower"
    }
    assert meta["project"]["name"] != "immunav" and "immunav" in meta["project"]["dependencies"]
    assert (EXAMPLE / "README.md").is_file()


@installed
def test_example_comes_from_its_own_distribution():
    [ep] = [ep for ep in md.entry_points(group="immunav.arbiters") if ep.name == "wall-follower-v0"]
    assert ep.dist.metadata["Name"] == "immunav-wall-follower"
    from immunav.framework import arbiters

    [info] = [i for i in arbiters().infos() if i.id == "wall-follower-v0"]
    assert info.origin.startswith("immunav-wall-follower ") and info.error is None


@installed
def test_immunav_run_with_the_wall_follower_passes():
    exe = shutil.which("immunav")  # the console script, as a user runs it
    cmd = [exe] if exe else [sys.executable, "-P", "-m", "immunav.framework.cli"]
    out = subprocess.run(
        [
            *cmd,
            "run",
            "--arbiter",
            "wall-follower",
            "--motion",
            "kinematic",
            "--time-limit",
            "100",
            "--seed",
            "0",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    row = json.loads(out.stdout.strip().splitlines()[-1])
    assert row["arbiter"] == "wall-follower" and row["passed"] is True and row["collisions"] == 0


@installed
def test_example_conforms():
    from immunav_wall_follower import WallFollower

    from immunav.framework.testing import check_arbiter

    check_arbiter(WallFollower, plugin_id="wall-follower-v0")
