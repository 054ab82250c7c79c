"""The paper's comparison (SPEC §5), ours beside it: the immune network against the random baseline.

Guo, Liu & Cui (2012), 10 runs each in their Webots simulation (§3): the immune network took **17 min** on average with **no
collisions**; the random algorithm took **25 min** on average and collided **7 times**. We run the same two
arbiters in ``one-door-v0`` (the paper's room and door, wheel dynamics, default noise) on seeds 0–9 (the paper's
size) and 0–99, through the batch runner and its SQLite store (so a second call only summarises).

How the measures differ:

- **time**: the paper's minutes are the average time its Webots robot took to "complete the path-planning
  task" (the paper says no more: not whether that is simulated or wall-clock time, nor whether a run that never
  passed is included); ours are *simulated seconds to pass the door*, the mean over the episodes
  that passed (failures are counted in the success rate; ``mean time (fail = limit)`` counts them at the
  1000 s limit). Only the ratio random / immune is comparable.
- **collisions**: the paper's "collided 7 times" reads as a total over its 10 runs (it may be a per-run mean);
  we give the total over the first 10 seeds and collisions per episode. A collision here is a new contact of
  the body with a wall or the door frame (docs/design.md).
- The paper's robot and its random algorithm's details are not given; ours is ``random-v0`` (a uniformly random
  behaviour held for 1 s).

    python benchmarks/paper_table.py [--seeds 10 100] [--db paper.sqlite] [--workers 1] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from immunav.framework import SimConfig
from immunav.framework.batch import ResultStore, make_executor, plan_jobs, run_batch, summarise

PAPER = {"idiotypic": {"runs": 10, "time": "17 min", "collisions": "0"},
         "random": {"runs": 10, "time": "25 min", "collisions": "7"}}
PAPER_RATIO = 25 / 17
ARBITERS = ("idiotypic", "random")


def run(sizes: tuple[int, ...] = (10, 100), db: str | Path | None = None, workers: int = 1,
        time_limit: float | None = None, progress: bool = False) -> dict[str, Any]:
    """Run (or find in ``db``) seeds ``0 .. max(sizes)-1`` of both arbiters; one result block per size."""
    cfg = SimConfig(time_limit=time_limit)
    jobs = plan_jobs(list(ARBITERS), ["one-door-v0"], list(range(max(sizes))), cfg)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(db) if db else Path(tmp) / "paper.sqlite"
        with ResultStore(path) as store:
            if store.missing(jobs):
                with make_executor("process", workers) as ex:
                    report = run_batch(jobs, store, ex, progress=progress)
                if report.failed:
                    raise RuntimeError(f"{len(report.failed)} episodes failed: {report.failed[0][1]}")
            rows = store.rows({j.config_key for j in jobs})
    out: dict[str, Any] = {"sizes": {}}
    for n in sizes:
        subset = [r for r in rows if r.seed < n]
        blocks = {}
        for g in summarise(subset):
            name = g.arbiter.split("-v")[0]
            times_all = [r.metrics["time_s"] for r in subset if r.arbiter == g.arbiter]
            blocks[name] = {"episodes": g.episodes, "passed": g.passed, "success_rate": g.success_rate,
                            "success_ci": [g.success_low, g.success_high], "mean_time_s": g.mean_time_s,
                            "median_time_s": g.median_time_s, "mean_time_fail_limit_s": statistics.fmean(times_all),
                            "total_collisions": g.total_collisions, "collisions_per_episode": g.collisions_per_episode,
                            "mean_fitness": g.mean_fitness}
        ratio = blocks["random"]["mean_time_fail_limit_s"] / blocks["idiotypic"]["mean_time_fail_limit_s"]
        out["sizes"][n] = {"arbiters": blocks, "time_ratio_random_over_immune": ratio}
    out["paper"] = {**PAPER, "time_ratio_random_over_immune": PAPER_RATIO}
    return out


def _s(t: float | None) -> str:
    return "- (none passed)" if t is None else f"{t:.1f} s"


def format_result(res: dict[str, Any]) -> str:
    from immunav.framework.batch.summary import _markdown

    lines = []
    head = ["arbiter", "paper: time", "ours: mean time to pass", "median", "mean time (fail = limit)",
            "passed (95 % CI)", "paper: collisions", "ours: collisions (total; per run)"]
    for n, block in res["sizes"].items():
        lines.append(f"\n{n} runs each (paper: 10), one-door-v0, wheel dynamics, default noise")
        body = []
        for name in ARBITERS:
            b, p = block["arbiters"][name], PAPER[name]
            lo, hi = b["success_ci"]
            body.append([name, p["time"], _s(b["mean_time_s"]), _s(b["median_time_s"]),
                         f"{b['mean_time_fail_limit_s']:.1f} s",
                         f"{b['passed']}/{b['episodes']} ({100 * lo:.1f}–{100 * hi:.1f} %)", p["collisions"],
                         f"{b['total_collisions']}; {b['collisions_per_episode']:.2f}"])
        lines.append(_markdown(head, body))
        lines.append(f"time ratio random / immune: paper {res['paper']['time_ratio_random_over_immune']:.2f}x, "
                     f"ours {block['time_ratio_random_over_immune']:.1f}x")
    lines.append("\nNote: the paper's times are minutes its Webots robot took to complete the task, measured in a "
                 "way it does not state; ours are simulated seconds to pass the door (see the module docstring). "
                 "Compare the direction and the ratio, not the units.")
    return "\n".join(lines)


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[10, 100], help="sizes to report (default: 10 100)")
    ap.add_argument("--db", type=Path, default=None, help="keep the episodes in this SQLite file (default: temporary)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = run(tuple(a.seeds), a.db, a.workers, progress=not a.json and sys.stderr.isatty())
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
