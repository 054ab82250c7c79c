"""Does the on-line reinforcement learn? Learning curves over the cycles of runs (paper §2.2).

Protocol (fixed before the figures were looked at): ``one-door-v0``, primitive behaviours, wheel dynamics, default
noise; ``--runs`` runs (seeds 0..N-1) of ``--cycles`` cycles each, every cycle from a fresh start pose in region
B, the arbiter's learnt affinities carried across the cycles of a run (never between runs). Starting mappings:

- ``hand``: the shipped hand-designed mapping, with learning on and, as the control, off;
- ``naive``: small random affinities (uniform [0, 0.1), drawn from the run's seed, no idiotope), learning on.

Per starting mapping: ``early_time_s`` and ``late_time_s``, the mean time per cycle over the first and the last
five cycles (a failed cycle counts at its 1000 s limit), ``early_pass_rate`` and ``late_pass_rate``, and the mean
run L_f with a 95 % t-interval. Targets: (a) from ``hand``, learning on is no worse than off (its mean run L_f
within the off runs' 95 % interval, or above it; a paired Wilcoxon signed-rank test is printed too); (b) from
``naive``, ``late_time_s`` <= ``early_time_s`` / 2 and the pass rate does not fall; (c) after ``--long-cycles``
(1000) cycles of one arbiter (``hand``, learning on, seed 0), no affinity is at a clip (neither the absolute
clip nor within 5 % of the decay's bound rate / decay, where further credit can no longer move it), and a seed
that passed at cycle 1 still passes with the learnt mapping.

    python benchmarks/learning.py [--runs 30] [--cycles 20] [--long-cycles 1000] [--plot curve.png] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from immunav.framework import SimConfig, arbiters, run_cycles, run_episode, scenarios
from immunav.framework.batch import plan_jobs, run_jobs
from immunav.framework.batch.summary import cycles_of, markdown_table, paired_wilcoxon

SCENARIO = "one-door-v0"
WINDOW = 5


def _conditions(runs: int) -> dict[str, list[str]]:
    """Condition name -> one arbiter spec per run (the naive mapping is drawn from the run's seed)."""
    return {
        "hand, learning": ["idiotypic:learn=true"] * runs,
        "hand, no learning": ["idiotypic"] * runs,
        "naive, learning": [f"idiotypic:learn=true,mapping=naive,naive_seed={s}" for s in range(runs)],
    }


def _t_interval(xs: list[float]) -> tuple[float, float, float]:
    from scipy.stats import t

    m = statistics.fmean(xs)
    if len(xs) < 2:
        return m, m, m
    half = float(t.ppf(0.975, len(xs) - 1)) * statistics.stdev(xs) / math.sqrt(len(xs))
    return m, m - half, m + half


def _curve(per_runs: list[list[dict[str, Any]]], limit: float) -> list[float]:
    """Mean time of cycle k over the runs (failures at the limit)."""
    n = min(len(p) for p in per_runs)
    return [statistics.fmean(p[k]["time_s"] if p[k]["passed"] else limit for p in per_runs) for k in range(n)]


def _block(rows: list[Any], limit: float) -> dict[str, Any]:
    per = [cycles_of(r.metrics) for r in rows]
    curve = _curve(per, limit)
    rate = [statistics.fmean(float(p[k]["passed"]) for p in per) for k in range(len(curve))]
    fit = [r.metrics["fitness"] for r in rows]
    m, lo, hi = _t_interval(fit)
    return {
        "runs": len(rows),
        "cycles": len(curve),
        "curve_time_s": curve,
        "curve_pass_rate": rate,
        "early_time_s": statistics.fmean(curve[:WINDOW]),
        "late_time_s": statistics.fmean(curve[-WINDOW:]),
        "early_pass_rate": statistics.fmean(rate[:WINDOW]),
        "late_pass_rate": statistics.fmean(rate[-WINDOW:]),
        "mean_fitness": m,
        "fitness_ci": [lo, hi],
        "fitness": fit,
        "collisions_per_run": statistics.fmean(r.metrics["collisions"] for r in rows),
        "max_drift": max((r.metrics.get("arbiter_stats", {}).get("max_drift", 0.0) for r in rows), default=0.0),
    }


def long_run(cycles: int, seed: int = 0) -> dict[str, Any]:
    """One arbiter learning over ``cycles`` cycles; then is cycle 1 of a seed that passed still passed?"""
    scen = scenarios().create(SCENARIO)
    arb = arbiters().create("idiotypic", {"learn": True})
    res = run_cycles(scen, arb, seed, SimConfig(cycles=cycles))
    stats = arb.stats()
    out: dict[str, Any] = {
        "cycles": res.metrics.cycles,
        "passes": res.metrics.passes,
        "max_drift": stats["max_drift"],
        "bound": arb.reinforcer.params.bound,
        "at_limit": stats["at_limit"],
        "limit": arb.reinforcer.params.limit,
        "saturated": stats["saturated"],
        "first_cycle_passed": bool(res.metrics.per_cycle[0]["passed"]),
        "last_100_pass_rate": statistics.fmean(float(c["passed"]) for c in res.metrics.per_cycle[-100:]),
    }
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "learnt.json"
        arb.save_mapping(path)
        learnt = arbiters().create("idiotypic", {"mapping": str(path)})
        again = run_episode(scen, learnt, seed)  # cycle 1 of the run (the same start), learnt mapping
    out["first_cycle_passed_after"] = bool(again.metrics.passed)
    out["first_cycle_time_after_s"] = again.metrics.time_s
    out["first_cycle_time_before_s"] = res.metrics.per_cycle[0]["time_s"]
    return out


def run(
    runs: int = 30,
    cycles: int = 20,
    long_cycles: int = 1000,
    workers: int | None = None,
    db: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    cfg = SimConfig(cycles=cycles)
    limit = scenarios().create(SCENARIO).time_limit
    conds = _conditions(runs)
    jobs = {
        name: [plan_jobs([spec], [SCENARIO], [s], cfg)[0] for s, spec in enumerate(specs)]
        for name, specs in conds.items()
    }
    stored = run_jobs([j for js in jobs.values() for j in js], db, workers, progress=progress)
    blocks = {name: _block(stored[k * runs : (k + 1) * runs], limit) for k, name in enumerate(conds)}
    on, off, naive = blocks["hand, learning"], blocks["hand, no learning"], blocks["naive, learning"]
    diff = [a - b for a, b in zip(on["fitness"], off["fitness"])]
    p = paired_wilcoxon(on["fitness"], off["fitness"])
    out: dict[str, Any] = {
        "scenario": SCENARIO,
        "runs": runs,
        "cycles": cycles,
        "window": WINDOW,
        "conditions": blocks,
        "hand": {k: on[k] for k in ("early_time_s", "late_time_s", "early_pass_rate", "late_pass_rate")},
        "naive": {k: naive[k] for k in ("early_time_s", "late_time_s", "early_pass_rate", "late_pass_rate")},
        "hand_on_minus_off_fitness": _t_interval(diff),
        "hand_on_vs_off_wilcoxon_p": p,
    }
    out["targets"] = {
        "a_hand_learning_no_worse": bool(on["mean_fitness"] >= off["fitness_ci"][0]),
        "b_naive_late_half_of_early": naive["late_time_s"] <= naive["early_time_s"] / 2,
        "b_naive_pass_rate_not_falling": naive["late_pass_rate"] >= naive["early_pass_rate"],
    }
    if long_cycles:
        out["long"] = long_run(long_cycles)
        # the absolute clip cannot be reached (Reinforcer refuses a limit the decay bound could reach), so "at a
        # clip" is measured against the bound itself: an affinity within 5 % of rate / decay is saturated
        out["targets"]["c_no_affinity_at_clip"] = out["long"]["at_limit"] == 0 and out["long"]["saturated"] == 0
        out["targets"]["c_first_cycle_still_passes"] = (
            not out["long"]["first_cycle_passed"] or out["long"]["first_cycle_passed_after"]
        )
    return out


def format_result(res: dict[str, Any]) -> str:
    head = [
        "start, learning",
        "early time (1–5)",
        "late time",
        "early pass rate",
        "late pass rate",
        "mean run L_f (95 % CI)",
        "collisions/run",
        "max drift",
    ]
    body = []
    for name, b in res["conditions"].items():
        body.append(
            [
                name,
                f"{b['early_time_s']:.1f} s",
                f"{b['late_time_s']:.1f} s",
                f"{100 * b['early_pass_rate']:.1f} %",
                f"{100 * b['late_pass_rate']:.1f} %",
                f"{b['mean_fitness']:.4f} ({b['fitness_ci'][0]:.4f}–{b['fitness_ci'][1]:.4f})",
                f"{b['collisions_per_run']:.2f}",
                f"{b['max_drift']:.2f}",
            ]
        )
    lines = [
        f"{res['scenario']}, primitive behaviours, {res['runs']} runs of {res['cycles']} cycles "
        f"(late: the last {res['window']}); failures count at 1000 s",
        markdown_table(head, body),
    ]
    m, lo, hi = res["hand_on_minus_off_fitness"]
    lines.append(
        f"hand, L_f learning on − off per run: {m:+.4f} (95 % CI {lo:+.4f} to {hi:+.4f}), paired Wilcoxon "
        f"p = {res['hand_on_vs_off_wilcoxon_p']:.3g}"
    )
    curve = res["conditions"]["naive, learning"]["curve_time_s"]
    lines.append("naive, learning: mean time per cycle " + " ".join(f"{t:.0f}" for t in curve))
    if "long" in res:
        L = res["long"]
        lines.append(
            f"long run: {L['cycles']} cycles, {L['passes']} passed ({100 * L['last_100_pass_rate']:.0f} % of "
            f"the last 100); largest change of an affinity {L['max_drift']:.3f} (bound {L['bound']:.2f}); "
            f"{L['saturated']} within 5 % of the bound, {L['at_limit']} at the clip ±{L['limit']:.0f}; cycle 1 passed {L['first_cycle_passed']} in "
            f"{L['first_cycle_time_before_s']:.1f} s, with the learnt mapping "
            f"{L['first_cycle_passed_after']} in {L['first_cycle_time_after_s']:.1f} s"
        )
    lines.append("targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in res["targets"].items()))
    return "\n".join(lines)


def plot(res: dict[str, Any], path: str | Path) -> Path:
    """Learning curves (mean time per cycle, pass rate) of every condition, to ``path`` (PNG or SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    for name, b in res["conditions"].items():
        ks = range(1, len(b["curve_time_s"]) + 1)
        ax1.plot(ks, b["curve_time_s"], marker="o", ms=3, label=name)
        ax2.plot(ks, [100 * r for r in b["curve_pass_rate"]], marker="o", ms=3, label=name)
    ax1.set_yscale("log")
    ax1.set_xlabel("cycle")
    ax1.set_ylabel("mean time (s, failure = 1000 s)")
    ax2.set_xlabel("cycle")
    ax2.set_ylabel("cycles passed (%)")
    ax2.set_ylim(-5, 105)
    from matplotlib.ticker import MaxNLocator

    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax2.legend(fontsize=8)
    fig.suptitle(f"Learning over cycles, {res['scenario']}, {res['runs']} runs", fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--long-cycles", type=int, default=1000, help="cycles of the long run (0: skip it)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--db", type=Path, default=None, help="keep the runs in this SQLite file (resumable)")
    ap.add_argument("--plot", type=Path, default=None, metavar="FILE", help="write the learning curves here")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.runs < 2 or a.cycles < 2 * WINDOW or a.long_cycles < 0:
        ap.error(f"need --runs >= 2, --cycles >= {2 * WINDOW} and --long-cycles >= 0")
    res = run(a.runs, a.cycles, a.long_cycles, a.workers, a.db, progress=not a.json and sys.stderr.isatty())
    if a.plot:
        print(f"wrote {plot(res, a.plot)}", file=sys.stderr)
    for b in res["conditions"].values():
        del b["fitness"]
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
