"""Figures of stored runs: the distributions per arbiter written by ``immunav bench --plots`` and the report
(time to pass, pass rate, collisions: :func:`write_plots`), and the report's other figures (each seed's run,
learning curves over cycles, training histories).

:func:`write_plots` draws one figure per measure, one panel per (scenario, settings), one box/bar per arbiter,
and writes PNG and SVG. The other functions return a matplotlib figure, or None when there is nothing to draw.
Drawn with matplotlib's Agg backend (headless), imported on first use.
"""

from __future__ import annotations

import functools
import math
import statistics
from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from ..validation import InputError, atomic_write
from .summary import GroupSummary, cycles_of

__all__ = ["write_plots", "per_seed_figure", "learning_figure", "history_figure", "has_cycles"]

_Key = tuple[str, str, str]  # (arbiter, scenario, settings)
_Draw = Callable[[Any, str, str, list[GroupSummary]], None]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _group_panels(groups: Sequence[GroupSummary]) -> dict[tuple[str, str], list[GroupSummary]]:
    out: dict[tuple[str, str], list[GroupSummary]] = defaultdict(list)
    for g in groups:
        out[(g.scenario, g.settings)].append(g)
    return dict(out)


def _title(scen: str, settings: str) -> str:
    return scen if settings == "default" else f"{scen}\n({settings})"


# ---------------------------------------------------------------------------------------------- distributions
def write_plots(
    rows: Iterable[Any], groups: Sequence[GroupSummary], out_dir: str | Path, formats: Sequence[str] = ("png", "svg")
) -> list[Path]:
    """Write ``times``, ``success`` and ``collisions`` figures to ``out_dir``; returns the files written."""
    plt = _plt()
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise InputError(
            f"cannot create the plots folder {str(out_dir)!r}: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    times: dict[_Key, list[float]] = defaultdict(list)
    colls: dict[_Key, list[int]] = defaultdict(list)
    for r in rows:
        key = (r.arbiter, r.scenario, r.settings)
        times[key] += [c["time_s"] for c in cycles_of(r.metrics) if c["passed"]]
        colls[key].append(r.metrics["collisions"])
    panels = _group_panels(groups)
    if not panels:
        return []
    width = max(4.5, 1.1 * max(len(gs) for gs in panels.values()) + 2.5)
    figures: list[tuple[str, str, float, _Draw]] = [
        ("times", "Time to pass (cycles that passed)", 4.2, functools.partial(_times_panel, times)),
        ("success", "Success rate", 4.0, _success_panel),
        ("collisions", "Collisions (bar: mean; dots: runs)", 4.0, functools.partial(_collisions_panel, colls)),
    ]
    written: list[Path] = []
    for stem, title, height, draw in figures:
        fig, axes = plt.subplots(1, len(panels), figsize=(width * len(panels), height), squeeze=False)
        try:
            for ax, ((scen, settings), gs) in zip(axes[0], panels.items()):
                draw(ax, scen, settings, gs)
                ax.set_title(_title(scen, settings), fontsize=10)
                ax.grid(axis="y", alpha=0.3)
            fig.suptitle(title, fontsize=11)
            fig.tight_layout()
            for fmt in formats:
                path = out_dir / f"{stem}.{fmt}"
                with atomic_write(path, "wb", what="figure") as fh:  # whole, or not there at all
                    fig.savefig(fh, dpi=130, format=fmt)
                written.append(path)
        finally:
            plt.close(fig)
    return written


def _times_panel(times: dict[_Key, list[float]], ax: Any, scen: str, settings: str, gs: list[GroupSummary]) -> None:
    """Box plot with every passed cycle as a dot; log scale when times span decades."""
    data = [times.get((g.arbiter, scen, settings), []) for g in gs]
    labels = [f"{g.arbiter}\n{g.passes}/{g.cycles} passed" for g in gs]
    pos = range(1, len(gs) + 1)
    ax.boxplot([d if d else [float("nan")] for d in data], positions=list(pos), widths=0.5, showfliers=False)
    for x, d in zip(pos, data):
        jitter = [x + 0.18 * ((i * 0.618) % 1 - 0.5) for i in range(len(d))]
        ax.scatter(jitter, d, s=9, alpha=0.5, color="tab:blue", zorder=3)
    flat = [t for d in data for t in d]
    if flat and min(flat) > 0 and max(flat) / min(flat) > 30:
        ax.set_yscale("log")
    ax.set_xticks(list(pos), labels, fontsize=8)
    ax.set_ylabel("time to pass the door (simulated s)")


def _success_panel(ax: Any, scen: str, settings: str, gs: list[GroupSummary]) -> None:
    """Pass rate with its 95 % Wilson interval."""
    x = range(len(gs))
    rates = [100 * g.success_rate for g in gs]
    err = [
        [100 * (g.success_rate - g.success_low) for g in gs],
        [100 * (g.success_high - g.success_rate) for g in gs],
    ]
    ax.bar(list(x), rates, yerr=err, capsize=4, color="tab:green", alpha=0.8)
    for xi, g in zip(x, gs):
        ax.text(xi, 2, f"{g.passes}/{g.cycles}", ha="center", fontsize=8, color="white")
    ax.set_xticks(list(x), [g.arbiter for g in gs], fontsize=8)
    ax.set_ylim(0, 105)
    ax.set_ylabel("cycles passed (%), 95 % Wilson interval")


def _collisions_panel(colls: dict[_Key, list[int]], ax: Any, scen: str, settings: str, gs: list[GroupSummary]) -> None:
    """Mean collisions per run as a bar, every run as a dot."""
    x = list(range(len(gs)))
    ax.bar(x, [g.collisions_per_run for g in gs], color="tab:red", alpha=0.6, label="mean")
    for xi, g in zip(x, gs):
        d = colls.get((g.arbiter, scen, settings), [])
        ax.scatter(
            [xi + 0.3 * ((i * 0.618) % 1 - 0.5) for i in range(len(d))], d, s=8, alpha=0.5, color="black", zorder=3
        )
        ax.text(xi, g.collisions_per_run, f"{g.collisions_per_run:.2f}", ha="center", va="bottom", fontsize=8)
    ax.set_xticks(x, [g.arbiter for g in gs], fontsize=8)
    ax.set_ylabel("collisions per run")


# ---------------------------------------------------------------------------------------------- the report's
def _row_panels(rows: Sequence[Any]) -> dict[tuple[str, str], dict[str, list[Any]]]:
    out: dict[tuple[str, str], dict[str, list[Any]]] = defaultdict(lambda: defaultdict(list))
    for r in rows:
        out[(r.scenario, r.settings)][r.arbiter].append(r)
    return {k: dict(v) for k, v in sorted(out.items())}


def per_seed_figure(rows: Sequence[Any]) -> Any:
    """Every run's simulated time against its seed, one marker series per arbiter: filled when every cycle
    passed, hollow when one failed; a red cross above a run that collided."""
    plt = _plt()
    panels = _row_panels(rows)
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
        for k, v in _row_panels(rows).items()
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
