"""Episodes per second of the batch runner with 1 and with 2 worker processes, measured in one run.

The episodes are the random arbiter in ``one-door-v0`` with kinematic motion and a 300 s limit (~0.1–0.4 s of
wall time each), so pool start-up does not dominate. Each pool is started and warmed up first (every worker
imports immunav and builds a PyBullet client), then timed over the same seeds; start-up is reported apart.
Target on the 2-core machine: speed-up >= 1.8×. As a yardstick the same pools also time plain CPU-bound
work, ``sum(range(n))`` (no simulation): the speed-up the machine itself gives two processes, which on shared 2-core
machines was seen between 1.6× and 1.9×.

    python benchmarks/parallel.py [--episodes 40] [--workers 1 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

from immunav.framework import SimConfig, WorldConfig
from immunav.framework.batch import ProcessExecutor, plan_jobs, progress_bar, run_job

TARGET = 1.8


def _measure(jobs: list[dict], workers: int) -> dict:
    t0 = time.perf_counter()
    ex = ProcessExecutor(workers)
    try:
        warm = [dict(jobs[i % len(jobs)], seed=10_000 + i) for i in range(workers * 2)]
        list(ex.imap_unordered(run_job, warm))  # every worker started, imported, connected
        startup = time.perf_counter() - t0
        t1 = time.perf_counter()
        outs = list(ex.imap_unordered(run_job, jobs))
        wall = time.perf_counter() - t1
    finally:
        ex.close()
    bad = [o.error for o in outs if not o.ok]
    if bad:
        raise RuntimeError(f"{len(bad)} episodes failed: {bad[0]}")
    sim_s = sum(o.value["metrics"]["time_s"] for o in outs)
    return {
        "workers": workers,
        "episodes": len(jobs),
        "wall_s": round(wall, 6),
        "startup_s": round(startup, 3),
        "episodes_per_s": round(len(jobs) / wall, 3),
        "simulated_s_per_s": round(sim_s / wall, 1),
    }


def yardstick(workers: int, tasks: int = 16, n: int = 15_000_000) -> float:
    """Tasks/s of a CPU-bound builtin (``sum(range(n))``, no simulation) on ``workers`` processes."""
    ex = ProcessExecutor(workers)
    try:
        list(ex.imap_unordered(sum, [range(10)] * (2 * workers)))
        t0 = time.perf_counter()
        outs = list(ex.imap_unordered(sum, [range(n)] * tasks))
        wall = time.perf_counter() - t0
    finally:
        ex.close()
    if not all(o.ok for o in outs):
        raise RuntimeError(f"yardstick task failed: {next(o.error for o in outs if not o.ok)}")
    return tasks / wall


def run(
    episodes: int = 40, workers: tuple[int, ...] = (1, 2), time_limit: float = 300.0, progress: bool = False
) -> dict:
    """Throughput per worker count; ``speedup`` is the largest count's episodes/s over the first's, and
    ``machine_speedup`` the same for the yardstick loop, measured alongside."""
    cfg = SimConfig(world=replace(WorldConfig(), motion="kinematic"), time_limit=time_limit)
    jobs = [j.to_dict() for j in plan_jobs(["random"], ["one-door-v0"], list(range(episodes)), cfg)]
    bar = progress_bar(len(workers) + 2, "parallel", enabled=progress, unit="step")
    rows = []
    for w in workers:
        rows.append(_measure(jobs, w))
        bar.update(1)
    # the verdict is taken on the figure as reported, so the table and its verdict never disagree
    speedup = round(rows[-1]["episodes_per_s"] / rows[0]["episodes_per_s"], 2)
    yard = []
    for w in (workers[0], workers[-1]):
        yard.append(yardstick(w))
        bar.update(1)
    bar.close()
    machine = yard[1] / yard[0]
    return {
        "rows": rows,
        "speedup": speedup,
        "target": TARGET,
        "meets_target": speedup >= TARGET,
        "machine_speedup": round(machine, 2),
    }


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--time-limit", type=float, default=300.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    res = run(a.episodes, tuple(a.workers), a.time_limit, progress=not a.json)  # a bar on a terminal only
    if a.json:
        print(json.dumps(res))
        return
    for r in res["rows"]:
        print(
            f"{r['workers']} worker(s): {r['episodes_per_s']:6.2f} episodes/s  ({r['episodes']} episodes in "
            f"{r['wall_s']:.2f} s, {r['simulated_s_per_s']:.0f} simulated s/s; start-up {r['startup_s']:.2f} s)"
        )
    print(f"speed-up {res['speedup']:.2f}x (target >= {TARGET}x): {'met' if res['meets_target'] else 'NOT met'}")
    print(
        f"yardstick: plain CPU-bound work (sum over a range) gets {res['machine_speedup']:.2f}x from the same pools on this "
        f"machine"
    )


if __name__ == "__main__":
    _main()
