"""The wheel holds every subpackage and data file; the checkout's folders never shadow other packages."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import immunav.agents
import immunav.framework
import immunav.scenarios

ROOT = Path(__file__).resolve().parents[1]
TOPS = ("framework", "scenarios", "agents")


def _expected_files() -> set[str]:
    out = set()
    for top in TOPS:
        for f in (ROOT / top).rglob("*"):
            if "__pycache__" in f.parts or not f.is_file():
                continue
            if f.suffix in (".py", ".json", ".toml", ".yaml", ".graphml", ".npz") or f.name == "py.typed":
                out.add("immunav/" + f.relative_to(ROOT).as_posix())
    return out


@pytest.mark.slow
def test_wheel_contains_every_subpackage_and_data_file(tmp_path: Path) -> None:
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps", "-w", str(tmp_path), "-q"],
        check=True,
        cwd=tmp_path,
    )
    wheels = list(tmp_path.glob("immunav-*.whl"))
    assert len(wheels) == 1, wheels
    names = set(zipfile.ZipFile(wheels[0]).namelist())
    missing = _expected_files() - names
    assert not missing, f"left out of the wheel: {sorted(missing)}"
    assert not any(n.startswith(("framework/", "agents/", "scenarios/")) for n in names), (
        "top-level framework/agents/scenarios must not be installed"
    )
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    text = zipfile.ZipFile(wheels[0]).read(entry).decode()
    assert "[immunav.arbiters]" in text and "random-v0" in text and "one-door-v0" in text
    assert "[immunav.commands]" in text and "immunav.framework.cli.run:COMMAND" in text


def test_subpackages_are_the_checkout_folders() -> None:
    for mod, top in ((immunav.framework, "framework"), (immunav.scenarios, "scenarios"), (immunav.agents, "agents")):
        assert Path(mod.__file__).resolve().parent == ROOT / top


def test_checkout_folders_are_not_importable_as_top_level_packages() -> None:
    code = (
        "import importlib.util, sys; print([m for m in ('framework', 'agents', 'scenarios') "
        "if (s := importlib.util.find_spec(m)) and s.origin and s.origin.startswith(sys.argv[1])])"
    )
    out = subprocess.run(
        [sys.executable, "-P", "-c", code, str(ROOT)], capture_output=True, text=True, cwd=ROOT, check=True
    ).stdout.strip()
    assert out == "[]"
