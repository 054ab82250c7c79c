"""Figures of stored runs for the HTML report: each seed's run, learning curves over cycles, training histories.

The distributions per arbiter (times, success, collisions) are :func:`immunav.framework.batch.plots.write_plots`'s;
these add what a report needs beside them. Every function returns a matplotlib figure (Agg) or None when there
is nothing to draw.
"""

from __future__ import annotations

import math
import statistics
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

from ..batch.summary import cycles_of

__all__ = ["per_seed_figure", "learning_figure", "history_figure", "has_cycles"]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _panels(rows: Sequence[Any]) -> dict[tuple[str, str], dict[str, list[Any]]]:
    out: dict[tuple[str, str], dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        out[(r.scenario, r.settings)][r.arbiter].append(r)
    return {k: dict(v) for k, v in sorted(out.items())}


def _title(scen: str, settings: str) -> str:
    return scen if settings == "default" else f"{scen}\n({settings})"


def per_seed_figure(rows: Sequence[Any]) -> Any:
    """Every run's simulated time against its seed, one marker series per arbiter: filled when every cycle
    passed, hollow when one failed; a red cross above a run that collided."""
    plt = _plt()
    panels = _panels(rows)
    n = len(panels)
    fig, axes = plt.subplots(n, 1, figsize=(10, 3.0 * n + 0.6), squeeze=False)
    cmap = plt.get_cmap("tab10")
    for ax, ((scen, settings), by_arb) in zip(axes[:, 0], panels.items()):
        times = []
        for k, (arb, rs) in enumerate(sorted(by_arb.items())):
            rs = sorted(rs, key=lambda r: r.seed)
            colour = cmap(k % 10)
            ok = [r for r in rs if _all_passed(r.metrics)]
            bad = [r for r in rs if not _all_passed(r.metrics)]
            ax.scatter([r.seed for r in ok], [r.metrics["time_s"] for r in ok], s=16, color=colour, label=arb)
            ax.scatter(
                [r.seed for r in bad],
                [r.metrics["time_s"] for r in bad],
                s=22,
                facecolors="none",
                edgecolors=[colour],
                label=f"{arb}: a cycle failed" if bad else None,
            )
            hit = [r for r in rs if r.metrics["collisions"] > 0]
            ax.scatter(
                [r.seed for r in hit], [r.metrics["time_s"] * 1.12 for r in hit], s=10, marker="x", color="tab:red"
            )
            times += [r.metrics["time_s"] for r in rs]
        if times and min(times) > 0 and max(times) / min(times) > 30:
            ax.set_yscale("log")
        ax.set_ylabel("run time (simulated s)", fontsize=8)
        ax.set_title(_title(scen, settings) + "  (red ×: the run collided)", fontsize=9, loc="left")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("seed")
    fig.suptitle("Each seed's run", fontsize=11)
    fig.tight_layout()
    return fig


def _all_passed(m: dict[str, Any]) -> bool:
    cs = cycles_of(m)
    return bool(cs) and all(c["passed"] for c in cs)


def has_cycles(rows: Sequence[Any]) -> bool:
    """Do any rows hold runs of more than one cycle?"""
    return any(len(r.metrics.get("per_cycle", ())) > 1 for r in rows)


def _mean_ci(xs: list[float]) -> tuple[float, float]:
    """Mean and the half width of its 95 % t-interval (0 for one value)."""
    m = statistics.fmean(xs)
    if len(xs) < 2:
        return m, 0.0
    from scipy.stats import t

    return m, float(t.ppf(0.975, len(xs) - 1)) * statistics.stdev(xs) / math.sqrt(len(xs))


def learning_figure(rows: Sequence[Any]) -> Any:
    """Learning curves of runs of cycles: per cycle index, the mean cycle time over the runs (a failed cycle at
    the time limit, as stored) with its 95 % t-interval, and the share of runs whose cycle passed."""
    panels = {
        k: v
        for k, v in _panels(rows).items()
        if any(len(r.metrics.get("per_cycle", ())) > 1 for rs in v.values() for r in rs)
    }
    if not panels:
        return None
    plt = _plt()
    n = len(panels)
    fig, axes = plt.subplots(2, n, figsize=(5.2 * n + 0.5, 6.2), squeeze=False, sharex="col")
    cmap = plt.get_cmap("tab10")
    for j, ((scen, settings), by_arb) in enumerate(panels.items()):
        top, bottom = axes[0, j], axes[1, j]
        for k, (arb, rs) in enumerate(sorted(by_arb.items())):
            per: dict[int, list[dict[str, Any]]] = defaultdict(list)
            for r in rs:
                for i, c in enumerate(cycles_of(r.metrics)):
                    per[i].append(c)
            idx = sorted(per)
            stats = [_mean_ci([c["time_s"] for c in per[i]]) for i in idx]
            x = [i + 1 for i in idx]
            colour = cmap(k % 10)
            top.plot(x, [m for m, _ in stats], marker="o", ms=3, color=colour, label=f"{arb} ({len(rs)} runs)")
            top.fill_between(x, [m - h for m, h in stats], [m + h for m, h in stats], color=colour, alpha=0.15)
            bottom.plot(
                x, [100 * sum(c["passed"] for c in per[i]) / len(per[i]) for i in idx], marker="o", ms=3, color=colour
            )
        top.set_title(_title(scen, settings), fontsize=9)
        top.set_ylabel("cycle time (s), mean and 95 % CI", fontsize=8)
        bottom.set_ylabel("runs whose cycle passed (%)", fontsize=8)
        bottom.set_xlabel("cycle of the run")
        bottom.set_ylim(-3, 103)
        top.legend(fontsize=7, frameon=False)
        for ax in (top, bottom):
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
    fig.suptitle("Learning over the cycles of a run", fontsize=11)
    fig.tight_layout()
    return fig


def history_figure(histories: dict[str, list[dict[str, Any]]]) -> Any:
    """Training histories (``immunav train``: best and mean fitness of each generation), one panel each."""
    histories = {k: v for k, v in histories.items() if v}
    if not histories:
        return None
    plt = _plt()
    n = len(histories)
    fig, axes = plt.subplots(1, n, figsize=(5.2 * n + 0.5, 3.6), squeeze=False)
    for ax, (name, hist) in zip(axes[0], histories.items()):
        gens = [int(h.get("generation", i)) + 1 for i, h in enumerate(hist)]
        ax.plot(gens, [h["best"] for h in hist], marker="o", ms=3, label="best of the generation")
        if all("mean" in h for h in hist):
            ax.plot(gens, [h["mean"] for h in hist], marker="o", ms=3, label="mean of the generation")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("generation")
        ax.set_ylabel("run fitness L_f (training seeds)", fontsize=8)
        ax.legend(fontsize=7, frameon=False)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    fig.suptitle("Offline training (immunav train)", fontsize=11)
    fig.tight_layout()
    return fig
