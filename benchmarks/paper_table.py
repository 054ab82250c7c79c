"""The paper's comparison (Guo, Liu & Cui 2012, §3) at its protocol, ours beside it.

The paper ran each algorithm 10 times in its Webots room: the immune network took **17 min** on average with
**no collisions**; the random algorithm took **25 min** and collided **7 times**. Its robot must find and pass the
door as many times as it can within a fixed time, each *cycle* from a fresh random pose in region B, with up to
1000 s per cycle (800 s penalty when it fails, 500 s per collision) and its reinforcement learning carried from
cycle to cycle. We run that protocol: 10 runs (seeds 0–9) per arbiter in ``one-door-v0`` (the paper's room and
door, wheel dynamics, default noise, primitive behaviours), each run **K = 10 cycles**, through the batch runner.

- **K**: the paper does not give its number of cycles. Its 17 min is longer than one 1000 s cycle, so a run
  has several; we take 10, enough for the reinforcement to act across cycles (``benchmarks/learning.py``
  measures its curve over 20) while a random run stays near an hour of simulated time. ``--cycles`` changes it.
- **Rows**: ``idiotypic`` with on-line reinforcement (``learn=true``: the paper's method, §2.2), the same network
  without it, the paper's ``random`` baseline (uniform over the 12 behaviours, held 1 s) and
  ``random-stimulated`` (uniform among the behaviours the present antigens stimulate), which separates what the
  antigens say from what the network does, and ``lookup`` (the network's mapping read as a table: the argmax
  of the antigens' paratope stimulation at each decision, no dynamics), which separates the mapping from the
  network's dynamics.
- **Time**: the paper's minutes are the average time its robot took to "complete the task", measured in a way it
  does not state; ours are the *simulated time of a whole run of K cycles* (a failed cycle counts its 1000 s), in
  minutes, and the mean time per pass. Only the direction and the ratio random / immune compare.
- **Collisions**: the paper's "collided 7 times" reads as a total over its 10 runs; we give the total over the 10
  runs and the mean per run.

    python benchmarks/paper_table.py [--runs 10] [--cycles 10] [--db paper.sqlite] [--workers N] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

from immunav.framework import BEHAVIOUR_SETS, Protocol, SimConfig
from immunav.framework.batch import plan_jobs, run_jobs, summarise
from immunav.framework.batch.summary import markdown_table

PAPER = {
    "idiotypic": {"runs": 10, "time": "17 min", "collisions": "0"},
    "random": {"runs": 10, "time": "25 min", "collisions": "7"},
}
PAPER_RATIO = 25 / 17
ROWS = {
    "idiotypic": "idiotypic:learn=true",
    "idiotypic, no learning": "idiotypic",
    "random": "random",
    "random-stimulated": "random-stimulated",
    "lookup": "lookup",
}


def run(
    runs: int = 10,
    cycles: int = 10,
    db: str | Path | None = None,
    workers: int | None = None,
    behaviours: str = "primitive",
    progress: bool = False,
) -> dict[str, Any]:
    """Run (or find in ``db``) seeds ``0 .. runs-1`` of every row, each a run of ``cycles`` cycles."""
    cfg = SimConfig(protocol=Protocol(cycles=cycles), behaviour_set=behaviours)
    out: dict[str, Any] = {"runs": runs, "cycles": cycles, "behaviours": behaviours, "arbiters": {}}
    jobs = {name: plan_jobs([spec], ["one-door-v0"], list(range(runs)), cfg) for name, spec in ROWS.items()}
    stored = run_jobs([j for js in jobs.values() for j in js], db, workers, progress=progress)
    for k, name in enumerate(ROWS):
        rows = stored[k * runs : (k + 1) * runs]
        g = summarise(rows)[0]
        run_min = [r.metrics["time_s"] / 60 for r in rows]
        out["arbiters"][name] = {
            "spec": ROWS[name],
            "runs": g.runs,
            "cycles": g.cycles,
            "passes": g.passes,
            "pass_rate": g.success_rate,
            "pass_rate_ci": [g.success_low, g.success_high],
            "mean_pass_time_s": g.mean_pass_time_s,
            "mean_run_min": statistics.fmean(run_min),
            "sd_run_min": statistics.stdev(run_min) if runs > 1 else 0.0,
            "total_collisions": g.total_collisions,
            "collisions_per_run": g.collisions_per_run,
            "mean_fitness": g.mean_fitness,
        }
    a = out["arbiters"]
    out["time_ratio_random_over_immune"] = a["random"]["mean_run_min"] / a["idiotypic"]["mean_run_min"]
    out["paper"] = {**PAPER, "time_ratio_random_over_immune": PAPER_RATIO}
    return out


def format_result(res: dict[str, Any]) -> str:
    head = [
        "arbiter",
        "paper: time",
        "ours: run of K cycles",
        "time per pass",
        "cycles passed (95 % CI)",
        "paper: collisions",
        "ours: collisions (total; per run)",
        "mean run L_f",
    ]
    body = []
    for name, b in res["arbiters"].items():
        p = PAPER.get(name, {"time": "-", "collisions": "-"})
        lo, hi = b["pass_rate_ci"]
        tp = "-" if b["mean_pass_time_s"] is None else f"{b['mean_pass_time_s']:.1f} s"
        body.append(
            [
                name,
                p["time"],
                f"{b['mean_run_min']:.1f} min (sd {b['sd_run_min']:.1f})",
                tp,
                f"{b['passes']}/{b['cycles']} ({100 * lo:.1f}–{100 * hi:.1f} %)",
                p["collisions"],
                f"{b['total_collisions']}; {b['collisions_per_run']:.2f}",
                f"{b['mean_fitness']:.3e}",
            ]
        )
    return "\n".join(
        [
            f"{res['runs']} runs each (paper: 10), K = {res['cycles']} cycles per run, one-door-v0, {res['behaviours']} "
            f"behaviours, wheel dynamics, default noise",
            markdown_table(head, body),
            f"run time ratio random / immune: paper {res['paper']['time_ratio_random_over_immune']:.2f}x, ours "
            f"{res['time_ratio_random_over_immune']:.1f}x",
            "\nNote: the paper's minutes are its Webots robot's time to complete the task, measured in a way it does not "
            "state; ours are the simulated time of a run of K cycles (see the module docstring). Compare the direction "
            "and the ratio, not the units.",
        ]
    )


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="runs per arbiter, seeds 0..N-1 (default: 10, the paper's)")
    ap.add_argument("--cycles", type=int, default=10, help="cycles per run (default: 10)")
    ap.add_argument("--behaviours", choices=BEHAVIOUR_SETS, default="primitive")
    ap.add_argument("--db", type=Path, default=None, help="keep the runs in this SQLite file (default: temporary)")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.runs < 2 or a.cycles < 1:
        ap.error(f"need --runs >= 2 and --cycles >= 1, got {a.runs}, {a.cycles}")
    res = run(a.runs, a.cycles, a.db, a.workers, a.behaviours, progress=not a.json and sys.stderr.isatty())
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
