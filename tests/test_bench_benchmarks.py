"""Smoke runs of the batch benchmarks, small (their figures are measured by running them, not here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path


ROOT = Path(__file__).resolve().parent.parent


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"bench_{name}", ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_parallel_benchmark_reports_both_worker_counts():
    res = _load("parallel").run(episodes=4, workers=(1, 2), time_limit=20.0)
    assert [r["workers"] for r in res["rows"]] == [1, 2]
    assert all(r["episodes"] == 4 and r["episodes_per_s"] > 0 for r in res["rows"])
    assert res["speedup"] > 0 and isinstance(res["meets_target"], bool) and res["machine_speedup"] > 0


def test_paper_table_puts_the_paper_beside_ours(tmp_path):
    mod = _load("paper_table")
    res = mod.run(sizes=(2,), db=tmp_path / "p.sqlite", time_limit=30.0)
    block = res["sizes"][2]["arbiters"]
    assert set(block) == {"idiotypic", "random"} and block["idiotypic"]["episodes"] == 2
    assert block["idiotypic"]["total_collisions"] == 0 and block["idiotypic"]["passed"] == 2
    text = mod.format_result(res)
    assert "17 min" in text and "25 min" in text and "ratio random / immune: paper 1.47x" in text
    again = mod.run(sizes=(2,), db=tmp_path / "p.sqlite", time_limit=30.0)  # from the store: same figures
    assert again["sizes"] == res["sizes"]
