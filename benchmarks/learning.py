"""Does the on-line reinforcement learn? Learning curves over the cycles of runs, against no learning (paper §2.2).

Protocol (fixed before the figures were looked at): ``one-door-v0``, primitive behaviours, wheel dynamics, default
noise; ``--runs`` runs (seeds ``--first-seed`` .. +N−1; the reported table uses 0..29, design used >= 1000) of
``--cycles`` cycles each, every cycle from a fresh start pose in region B, the arbiter's learnt affinities carried
across the cycles of a run (never between runs). Starting mappings, each with learning on and, as its control, off
(the very same arbiter spec without ``learn=true``: the control *is* the learning-off arbiter):

- ``hand``: the shipped hand-designed mapping;
- ``naive``: small random affinities (uniform [0, 0.1), drawn from the run's seed, no idiotope).

``--options k=v,...`` adds arbiter options to the learning arm only (e.g. the learning mechanisms of ours,
docs/idiotypic.md §5). Per starting mapping and arm: the mean time of every cycle over the runs (a failed cycle
counts at its 1000 s limit) with a 95 % t-interval, the share of runs that passed it with a Wilson interval, and
collisions per cycle; ``early_time_s`` / ``late_time_s``, the mean over cycles 1–5 / the last five,
``early_pass_rate`` / ``late_pass_rate``, ``collisions_early`` / ``collisions_late`` (collisions per run in those
five cycles), and the mean run L_f with a 95 % t-interval. Targets: (a) from ``hand``, learning on is no worse
than off (its mean run L_f within the off runs' 95 % interval, or above it; a paired Wilcoxon signed-rank test is
printed too); (b) from ``naive``, ``late_time_s`` <= ``early_time_s`` / 2, the pass rate not falling and the
collisions per run falling; (c) after ``--long-cycles`` (1000) cycles of one arbiter (``hand``, learning on,
seed 0), no affinity is at a clip (neither the absolute clip nor within 5 % of the decay's bound rate / decay) and
a seed that passed at cycle 1 still passes with the learnt mapping.

``--sweep`` measures instead the paper's time-scale trade-off: a grid of ``learning_rate`` (0: learning off) ×
the network's ``time_scale``, ``--sweep-runs`` runs of ``--cycles`` cycles per cell from ``--sweep-start``
(:func:`sweep`).

    python benchmarks/learning.py [--runs 30] [--naive-runs N] [--cycles 20] [--first-seed 0] [--options k=v,...]
        [--starts hand,naive] [--long-cycles 1000] [--db runs.sqlite] [--plot curves.png] [--json] [--sweep ...]

The table of docs/idiotypic.md §8.4 (the options fixed on seeds >= 1000 first, §5.1):

    python benchmarks/learning.py --runs 30 --long-cycles 0 --workers 2 \
        --options credit_interval_s=1,stuck_tie_penalty=true,progress_credit=true --plot curves.png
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

from immunav.framework import ConfigError, Protocol, SimConfig, arbiters, run_cycles, run_episode, scenarios
from immunav.framework.batch import plan_jobs, run_jobs, wilson_interval
from immunav.framework.batch.summary import cycles_of, markdown_table, paired_wilcoxon

SCENARIO = "one-door-v0"
WINDOW = 5
STARTS = ("hand", "naive")
KEYS = ("early_time_s", "late_time_s", "early_pass_rate", "late_pass_rate", "collisions_early", "collisions_late")


def control_spec(start: str, seed: int) -> str:
    """The learning-off arbiter of a starting mapping for the run of ``seed`` (the naive mapping is drawn from it)."""
    if start == "hand":
        return "idiotypic"
    if start == "naive":
        return f"idiotypic:mapping=naive,naive_seed={seed}"
    raise ValueError(f"unknown starting mapping {start!r}; choose from {', '.join(STARTS)}")


def learning_spec(start: str, seed: int, options: str = "") -> str:
    """The control's spec with ``learn=true`` and ``options`` added: nothing else differs."""
    base = control_spec(start, seed)
    extra = "learn=true" + (f",{options}" if options else "")
    return f"{base}{',' if ':' in base else ':'}{extra}"


def conditions(runs: dict[str, int], first_seed: int, options: str = "") -> dict[str, tuple[str, bool, list[str]]]:
    """Condition name -> (start, learning, one arbiter spec per run) for the seeds first_seed.. of each start."""
    out: dict[str, tuple[str, bool, list[str]]] = {}
    for start, n in runs.items():
        seeds = range(first_seed, first_seed + n)
        out[f"{start}, learning"] = (start, True, [learning_spec(start, s, options) for s in seeds])
        out[f"{start}, no learning"] = (start, False, [control_spec(start, s) for s in seeds])
    return out


def t_interval(xs: list[float]) -> tuple[float, float, float]:
    """Mean and its 95 % t-interval."""
    from scipy.stats import t

    m = statistics.fmean(xs)
    if len(xs) < 2:
        return m, m, m
    half = float(t.ppf(0.975, len(xs) - 1)) * statistics.stdev(xs) / math.sqrt(len(xs))
    return m, m - half, m + half


def block(rows: list[Any], limit: float) -> dict[str, Any]:
    """The curves and window figures of one condition's runs."""
    per = [cycles_of(r.metrics) for r in rows]
    n = min(len(p) for p in per)
    times = [[p[k]["time_s"] if p[k]["passed"] else limit for p in per] for k in range(n)]
    passed = [sum(bool(p[k]["passed"]) for p in per) for k in range(n)]
    hits = [[p[k]["collisions"] for p in per] for k in range(n)]
    curve = [t_interval(ts) for ts in times]
    col_early = [sum(hits[k][r] for k in range(WINDOW)) for r in range(len(per))]
    col_late = [sum(hits[k][r] for k in range(n - WINDOW, n)) for r in range(len(per))]
    fit = [r.metrics["fitness"] for r in rows]
    m, lo, hi = t_interval(fit)
    late_runs = [statistics.fmean(times[k][r] for k in range(n - WINDOW, n)) for r in range(len(per))]
    return {
        "runs": len(rows),
        "cycles": n,
        "curve_time_s": [c[0] for c in curve],
        "curve_time_ci": [[c[1], c[2]] for c in curve],
        "curve_pass_rate": [k / len(per) for k in passed],
        "curve_pass_ci": [list(wilson_interval(k, len(per))) for k in passed],
        "curve_collisions": [statistics.fmean(h) for h in hits],
        "early_time_s": statistics.fmean(c[0] for c in curve[:WINDOW]),
        "late_time_s": statistics.fmean(c[0] for c in curve[-WINDOW:]),
        "early_pass_rate": sum(passed[:WINDOW]) / (WINDOW * len(per)),
        "late_pass_rate": sum(passed[-WINDOW:]) / (WINDOW * len(per)),
        "collisions_early": statistics.fmean(col_early),
        "collisions_late": statistics.fmean(col_late),
        "early_time_ci": list(
            t_interval([statistics.fmean(times[k][r] for k in range(WINDOW)) for r in range(len(per))])[1:]
        ),
        "late_time_ci": list(t_interval(late_runs)[1:]),
        "early_pass_ci": list(wilson_interval(sum(passed[:WINDOW]), WINDOW * len(per))),
        "late_pass_ci": list(wilson_interval(sum(passed[-WINDOW:]), WINDOW * len(per))),
        "collisions_early_ci": list(t_interval([float(c) for c in col_early])[1:]),
        "collisions_late_ci": list(t_interval([float(c) for c in col_late])[1:]),
        "late_run_time_s": late_runs,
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
    res = run_cycles(scen, arb, seed, SimConfig(protocol=Protocol(cycles=cycles)))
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


def plan(
    conds: dict[str, tuple[str, bool, list[str]]], cycles: int, first_seed: int, time_limit: float | None = None
) -> dict[str, list[Any]]:
    """Condition name -> its batch jobs, run k on seed ``first_seed + k`` (a learning run and its control share
    the seed, and so the arena, start poses and noise)."""
    cfg = SimConfig(protocol=Protocol(cycles=cycles, time_limit=time_limit))
    return {
        name: [plan_jobs([spec], [SCENARIO], [first_seed + k], cfg)[0] for k, spec in enumerate(specs)]
        for name, (_, _, specs) in conds.items()
    }


def _summary(on: dict[str, Any], off: dict[str, Any]) -> dict[str, Any]:
    """The issue's per-start object: the learning arm's window figures and the control's under ``control``."""
    return {**{k: on[k] for k in KEYS}, "control": {k: off[k] for k in KEYS}}


def run(
    runs: int = 30,
    cycles: int = 20,
    long_cycles: int = 1000,
    workers: int | None = None,
    db: str | Path | None = None,
    progress: bool = False,
    *,
    first_seed: int = 0,
    naive_runs: int | None = None,
    options: str = "",
    starts: tuple[str, ...] = STARTS,
    time_limit: float | None = None,
) -> dict[str, Any]:
    limit = time_limit or scenarios().create(SCENARIO).time_limit
    n_runs = {s: (naive_runs or runs) if s == "naive" else runs for s in starts}
    conds = conditions(n_runs, first_seed, options)
    jobs = plan(conds, cycles, first_seed, time_limit)
    stored = run_jobs([j for js in jobs.values() for j in js], db, workers, progress=progress)
    blocks, at = {}, 0
    for name, js in jobs.items():
        blocks[name] = block(stored[at : at + len(js)], limit)
        at += len(js)
    out: dict[str, Any] = {
        "scenario": SCENARIO,
        "runs": n_runs,
        "cycles": cycles,
        "first_seed": first_seed,
        "options": options,
        "window": WINDOW,
        "specs": {name: specs[0] for name, (_, _, specs) in conds.items()},
        "conditions": blocks,
        "targets": {},
        "tests": {},
    }
    for start in starts:
        on, off = blocks[f"{start}, learning"], blocks[f"{start}, no learning"]
        out[start] = _summary(on, off)
        out["tests"][start] = {
            "fitness_on_minus_off": t_interval([a - b for a, b in zip(on["fitness"], off["fitness"])]),
            "fitness_wilcoxon_p": paired_wilcoxon(on["fitness"], off["fitness"]),
            "late_time_wilcoxon_p": paired_wilcoxon(on["late_run_time_s"], off["late_run_time_s"]),
        }
    if "hand" in starts:
        on, off = blocks["hand, learning"], blocks["hand, no learning"]
        out["targets"]["a_hand_learning_no_worse"] = bool(on["mean_fitness"] >= off["fitness_ci"][0])
    if "naive" in starts:
        nv = blocks["naive, learning"]
        out["targets"]["b_naive_late_half_of_early"] = nv["late_time_s"] <= nv["early_time_s"] / 2
        out["targets"]["b_naive_pass_rate_not_falling"] = nv["late_pass_rate"] >= nv["early_pass_rate"]
        out["targets"]["b_naive_collisions_falling"] = nv["collisions_late"] < nv["collisions_early"]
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
        "runs",
        "time, cycles 1–5",
        "time, last 5",
        "passed, 1–5",
        "passed, last 5",
        "collisions/run, 1–5",
        "collisions/run, last 5",
        "mean run L_f (95 % CI)",
    ]
    body = []
    for name, b in res["conditions"].items():
        body.append(
            [
                name,
                str(b["runs"]),
                _window(b, "early"),
                _window(b, "late"),
                _rate(b, "early"),
                _rate(b, "late"),
                _coll(b, "early"),
                _coll(b, "late"),
                f"{b['mean_fitness']:.4f} ({b['fitness_ci'][0]:.4f}–{b['fitness_ci'][1]:.4f})",
            ]
        )
    seeds = f"seeds {res['first_seed']}.."
    lines = [
        f"{res['scenario']}, primitive behaviours, runs of {res['cycles']} cycles, {seeds}; failures count at the "
        f"limit; 95 % intervals (time, collisions: t over runs; passed: Wilson over cycles)"
        + (f"; learning options: {res['options']}" if res["options"] else ""),
        markdown_table(head, body),
    ]
    for start, t in res["tests"].items():
        m, lo, hi = t["fitness_on_minus_off"]
        lines.append(
            f"{start}, L_f learning on − off per run: {m:+.5f} (95 % CI {lo:+.5f} to {hi:+.5f}), paired Wilcoxon "
            f"p = {t['fitness_wilcoxon_p']:.3g}; time over the last {res['window']} cycles, on vs off: p = "
            f"{t['late_time_wilcoxon_p']:.3g}"
        )
    for name, b in res["conditions"].items():
        lines.append(f"{name}: mean time per cycle " + " ".join(f"{t:.0f}" for t in b["curve_time_s"]))
    if "long" in res:
        L = res["long"]
        lines.append(
            f"long run: {L['cycles']} cycles, {L['passes']} passed ({100 * L['last_100_pass_rate']:.0f} % of "
            f"the last 100); largest change of an affinity {L['max_drift']:.3f} (bound {L['bound']:.2f}); "
            f"{L['saturated']} within 5 % of the bound, {L['at_limit']} at the clip ±{L['limit']:.0f}; cycle 1 "
            f"passed {L['first_cycle_passed']} in {L['first_cycle_time_before_s']:.1f} s, with the learnt mapping "
            f"{L['first_cycle_passed_after']} in {L['first_cycle_time_after_s']:.1f} s"
        )
    lines.append("targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in res["targets"].items()))
    return "\n".join(lines)


def _window(b: dict[str, Any], w: str) -> str:
    lo, hi = b[f"{w}_time_ci"]
    return f"{b[f'{w}_time_s']:.1f} s ({lo:.0f}–{hi:.0f})"


def _rate(b: dict[str, Any], w: str) -> str:
    lo, hi = b[f"{w}_pass_ci"]
    return f"{100 * b[f'{w}_pass_rate']:.0f} % ({100 * lo:.0f}–{100 * hi:.0f})"


def _coll(b: dict[str, Any], w: str) -> str:
    lo, hi = b[f"collisions_{w}_ci"]
    return f"{b[f'collisions_{w}']:.2f} ({max(0.0, lo):.2f}–{hi:.2f})"


def plot(res: dict[str, Any], path: str | Path) -> Path:
    """Learning curves with their 95 % intervals (time per cycle, share passed, collisions), learning on against
    its control, one column per starting mapping, to ``path`` (PNG or SVG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    starts = [s for s in STARTS if f"{s}, learning" in res["conditions"]]
    fig, axes = plt.subplots(3, len(starts), figsize=(5 * len(starts), 8.5), squeeze=False, sharex=True)
    for col, start in enumerate(starts):
        for arm, colour in (("learning", "C0"), ("no learning", "C1")):
            b = res["conditions"][f"{start}, {arm}"]
            ks = list(range(1, b["cycles"] + 1))
            label = f"{arm} ({b['runs']} runs)"
            ax = axes[0][col]
            ax.plot(ks, b["curve_time_s"], color=colour, marker="o", ms=3, label=label)
            ax.fill_between(ks, *zip(*b["curve_time_ci"]), color=colour, alpha=0.2)
            ax = axes[1][col]
            ax.plot(ks, [100 * r for r in b["curve_pass_rate"]], color=colour, marker="o", ms=3, label=label)
            ax.fill_between(ks, *zip(*[(100 * lo, 100 * hi) for lo, hi in b["curve_pass_ci"]]), color=colour, alpha=0.2)
            axes[2][col].plot(ks, b["curve_collisions"], color=colour, marker="o", ms=3, label=label)
        axes[0][col].set_title(f"start: {start}", fontsize=10)
        axes[0][col].set_yscale("log")
        axes[0][col].set_ylabel("time per cycle (s, failure = limit)")
        axes[1][col].set_ylabel("runs passing the cycle (%)")
        axes[1][col].set_ylim(-5, 105)
        axes[2][col].set_ylabel("collisions in the cycle (mean)")
        axes[2][col].set_xlabel("cycle")
        axes[0][col].legend(fontsize=8)
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    fig.suptitle(
        f"On-line reinforcement over cycles, {res['scenario']}, seeds {res['first_seed']}.. (bands: 95 % intervals)",
        fontsize=10,
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def parse_floats(text: str, flag: str) -> list[float]:
    """A comma-separated list of finite numbers >= 0 (1..8 of them), or a ValueError naming ``flag``."""
    try:
        xs = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{flag} {text!r}: give comma-separated numbers") from None
    if not 1 <= len(xs) <= 8 or not all(math.isfinite(x) and 0 <= x <= 100 for x in xs):
        raise ValueError(f"{flag} {text!r}: give 1 to 8 numbers in [0, 100]")
    return xs


def sweep_spec(start: str, seed: int, rate: float, time_scale: float, options: str = "") -> str:
    """One cell's arbiter: the control of ``start`` at ``time_scale``, learning at ``rate`` (0: off)."""
    base = control_spec(start, seed)
    opts = f"time_scale={time_scale:g}" + (f",learn=true,learning_rate={rate:g}" if rate > 0 else "")
    if rate > 0 and options:
        opts += f",{options}"
    return f"{base}{',' if ':' in base else ':'}{opts}"


def sweep(
    rates: list[float],
    time_scales: list[float],
    runs: int = 3,
    cycles: int = 10,
    start: str = "hand",
    scenario: str = SCENARIO,
    first_seed: int = 0,
    workers: int | None = None,
    db: str | Path | None = None,
    *,
    progress: bool = False,
    options: str = "",
    time_limit: float | None = None,
) -> dict[str, Any]:
    """The paper's trade-off (§2.2): every (learning rate, time scale) cell, ``runs`` runs of ``cycles`` cycles on
    the same seeds (paired across cells)."""
    cfg = SimConfig(protocol=Protocol(cycles=cycles, time_limit=time_limit))
    limit = time_limit or scenarios().create(scenario).time_limit
    seeds = range(first_seed, first_seed + runs)
    grid = [(ts, r) for ts in time_scales for r in rates]
    jobs = [plan_jobs([sweep_spec(start, s, r, ts, options)], [scenario], [s], cfg)[0] for ts, r in grid for s in seeds]
    stored = run_jobs(jobs, db, workers, progress=progress)
    cells = []
    for k, (ts, r) in enumerate(grid):
        rows = stored[k * runs : (k + 1) * runs]
        b = block(rows, limit)
        per = [c for row in rows for c in cycles_of(row.metrics)]
        n_pass = sum(bool(c["passed"]) for c in per)
        cells.append(
            {
                "learning_rate": r,
                "time_scale": ts,
                "spec": sweep_spec(start, first_seed, r, ts, options),
                "runs": runs,
                "mean_time_s": statistics.fmean(b["curve_time_s"]),
                "pass_rate": n_pass / len(per),
                "pass_ci": list(wilson_interval(n_pass, len(per))),
                "collisions_per_run": b["collisions_per_run"],
                **{k2: b[k2] for k2 in KEYS},
                "mean_fitness": b["mean_fitness"],
                "fitness_ci": b["fitness_ci"],
            }
        )
    return {
        "scenario": scenario,
        "start": start,
        "runs": runs,
        "cycles": cycles,
        "first_seed": first_seed,
        "options": options,
        "learning_rates": rates,
        "time_scales": time_scales,
        "cells": cells,
    }


def format_sweep(res: dict[str, Any]) -> str:
    head = [
        "time scale",
        "learning rate",
        "passed (95 % CI)",
        "mean time/cycle",
        "time 1–5 → last 5",
        "collisions/run",
        "mean run L_f (95 % CI)",
    ]
    body = [
        [
            f"{c['time_scale']:g}",
            "off" if c["learning_rate"] == 0 else f"{c['learning_rate']:g}",
            f"{100 * c['pass_rate']:.0f} % ({100 * c['pass_ci'][0]:.0f}–{100 * c['pass_ci'][1]:.0f})",
            f"{c['mean_time_s']:.1f} s",
            f"{c['early_time_s']:.0f} → {c['late_time_s']:.0f} s",
            f"{c['collisions_per_run']:.2f}",
            f"{c['mean_fitness']:.2e} ({c['fitness_ci'][0]:.2e}–{c['fitness_ci'][1]:.2e})",
        ]
        for c in res["cells"]
    ]
    return (
        f"learning rate × time scale, {res['scenario']}, start {res['start']}, {res['runs']} runs of "
        f"{res['cycles']} cycles per cell (seeds {res['first_seed']}..{res['first_seed'] + res['runs'] - 1}, "
        "paired); failures count at the limit\n" + markdown_table(head, body)
    )


def plot_sweep(res: dict[str, Any], path: str | Path) -> Path:
    """Three heat maps over (learning rate, time scale): share passed, mean time per cycle, collisions per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rates, scales = res["learning_rates"], res["time_scales"]
    cell = {(c["time_scale"], c["learning_rate"]): c for c in res["cells"]}
    panels = (
        ("pass_rate", "cycles passed (%)", 100.0, "{:.0f}"),
        ("mean_time_s", "mean time per cycle (s)", 1.0, "{:.1f}"),
        ("collisions_per_run", "collisions per run", 1.0, "{:.1f}"),
    )
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    for ax, (key, title, scale, fmt) in zip(axes, panels):
        z = np.array([[scale * cell[(ts, r)][key] for r in rates] for ts in scales])
        im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis_r" if key != "pass_rate" else "viridis")
        for i in range(len(scales)):
            for j in range(len(rates)):
                ax.text(
                    j,
                    i,
                    fmt.format(z[i, j]),
                    ha="center",
                    va="center",
                    fontsize=8,
                    bbox={"facecolor": "white", "alpha": 0.6, "lw": 0},
                )
        ax.set_xticks(range(len(rates)), ["off" if r == 0 else f"{r:g}" for r in rates])
        ax.set_yticks(range(len(scales)), [f"{s:g}" for s in scales])
        ax.set_xlabel("learning rate")
        ax.set_ylabel("time scale")
        ax.set_title(title, fontsize=10)
        fig.colorbar(im, ax=ax, shrink=0.8)
    fig.suptitle(
        f"Learning rate × time scale, {res['scenario']}, start {res['start']}, {res['runs']} runs × "
        f"{res['cycles']} cycles per cell",
        fontsize=10,
    )
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=30)
    ap.add_argument("--naive-runs", type=int, default=None, help="runs from the naive mapping (default: --runs)")
    ap.add_argument("--cycles", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=0, help="the first run's seed (design: >= 1000)")
    ap.add_argument("--starts", default=",".join(STARTS), help="starting mappings, comma-separated: hand, naive")
    ap.add_argument("--options", default="", help="arbiter options of the learning arm only, k=v,...")
    ap.add_argument("--long-cycles", type=int, default=1000, help="cycles of the long run (0: skip it)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--db", type=Path, default=None, help="keep the runs in this SQLite file (resumable)")
    ap.add_argument("--plot", type=Path, default=None, metavar="FILE", help="write the learning curves here")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--sweep", action="store_true", help="the learning rate × time scale grid instead")
    ap.add_argument("--sweep-rates", default="0,0.005,0.02,0.08", help="learning rates (0: learning off)")
    ap.add_argument("--sweep-time-scales", default="0.1,0.5,3", help="the network's time scales")
    ap.add_argument("--sweep-runs", type=int, default=3, help="runs per cell")
    ap.add_argument("--sweep-start", default="hand", choices=STARTS)
    ap.add_argument("--sweep-scenario", default=SCENARIO)
    a = ap.parse_args()
    starts = tuple(s.strip() for s in a.starts.split(",") if s.strip())
    bad = [s for s in starts if s not in STARTS]
    if bad or not starts:
        ap.error(f"--starts {a.starts!r}: choose from {', '.join(STARTS)}")
    if not (2 <= a.runs <= 1000) or (a.naive_runs is not None and not 2 <= a.naive_runs <= 1000):
        ap.error(f"--runs and --naive-runs must be in 2..1000, got {a.runs} and {a.naive_runs}")
    if not (2 * WINDOW <= a.cycles <= 1000) or not (0 <= a.long_cycles <= 100_000) or not (0 <= a.first_seed < 2**31):
        ap.error(f"need --cycles in {2 * WINDOW}..1000, --long-cycles in 0..100000 and --first-seed in 0..2^31-1")
    progress = not a.json and sys.stderr.isatty()
    if a.sweep:
        try:
            rates, scales = (
                parse_floats(a.sweep_rates, "--sweep-rates"),
                parse_floats(a.sweep_time_scales, "--sweep-time-scales"),
            )
        except ValueError as exc:
            ap.error(str(exc))
        if not 1 <= a.sweep_runs <= 100:
            ap.error(f"--sweep-runs must be in 1..100, got {a.sweep_runs}")
        try:
            res = sweep(
                rates,
                scales,
                a.sweep_runs,
                a.cycles,
                a.sweep_start,
                a.sweep_scenario,
                a.first_seed,
                a.workers,
                a.db,
                progress=progress,
                options=a.options,
            )
        except ConfigError as exc:
            ap.error(str(exc))
        if a.plot:
            print(f"wrote {plot_sweep(res, a.plot)}", file=sys.stderr)
        print(json.dumps(res) if a.json else format_sweep(res))
        return
    try:
        res = run(
            a.runs,
            a.cycles,
            a.long_cycles,
            a.workers,
            a.db,
            progress,
            first_seed=a.first_seed,
            naive_runs=a.naive_runs,
            options=a.options,
            starts=starts,
        )
    except ConfigError as exc:
        ap.error(str(exc))
    if a.plot:
        print(f"wrote {plot(res, a.plot)}", file=sys.stderr)
    for b in res["conditions"].values():
        del b["fitness"], b["late_run_time_s"]
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
