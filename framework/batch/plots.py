"""Figures of stored runs, to PNG and SVG: time-to-pass distributions, pass rates, collisions.

One figure per measure, one panel per (scenario, settings), one box/bar per arbiter. Drawn with matplotlib's
Agg backend (headless).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

from ..validation import InputError, atomic_write
from .summary import GroupSummary, cycles_of

__all__ = ["write_plots"]


def _panels(groups: Sequence[GroupSummary]) -> dict[tuple[str, str], list[GroupSummary]]:
    out: dict[tuple[str, str], list[GroupSummary]] = defaultdict(list)
    for g in groups:
        out[(g.scenario, g.settings)].append(g)
    return dict(out)


def _title(scen: str, settings: str) -> str:
    return scen if settings == "default" else f"{scen}\n({settings})"


def write_plots(
    rows: Iterable[Any], groups: Sequence[GroupSummary], out_dir: str | Path, formats: Sequence[str] = ("png", "svg")
) -> list[Path]:
    """Write ``times``, ``success`` and ``collisions`` figures to ``out_dir``; returns the files written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except (OSError, ValueError) as exc:
        raise InputError(
            f"cannot create the plots folder {str(out_dir)!r}: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    times: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    colls: dict[tuple[str, str, str], list[int]] = defaultdict(list)
    for r in rows:
        key = (r.arbiter, r.scenario, r.settings)
        times[key] += [c["time_s"] for c in cycles_of(r.metrics) if c["passed"]]
        colls[key].append(r.metrics["collisions"])
    panels = _panels(groups)
    n = len(panels)
    if not n:
        return []
    width = max(4.5, 1.1 * max(len(gs) for gs in panels.values()) + 2.5) if panels else 5
    written: list[Path] = []

    def figure(stem: str, title: str, height: float, draw: Callable[[Any, str, str, list[GroupSummary]], None]) -> None:
        """One panel per (scenario, settings), each drawn by ``draw``, titled, gridded, saved in every format."""
        fig, axes = plt.subplots(1, n, figsize=(width * n, height), squeeze=False)
        for ax, ((scen, settings), gs) in zip(axes[0], panels.items()):
            draw(ax, scen, settings, gs)
            ax.set_title(_title(scen, settings), fontsize=10)
            ax.grid(axis="y", alpha=0.3)
        fig.suptitle(title, fontsize=11)
        fig.tight_layout()
        try:
            for fmt in formats:
                path = out_dir / f"{stem}.{fmt}"
                with atomic_write(path, "wb", what="figure") as fh:  # whole, or not there at all
                    fig.savefig(fh, dpi=130, format=fmt)
                written.append(path)
        finally:
            plt.close(fig)

    def times_panel(ax: Any, scen: str, settings: str, gs: list[GroupSummary]) -> None:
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

    def success_panel(ax: Any, scen: str, settings: str, gs: list[GroupSummary]) -> None:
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

    def collisions_panel(ax: Any, scen: str, settings: str, gs: list[GroupSummary]) -> None:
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

    figure("times", "Time to pass (cycles that passed)", 4.2, times_panel)
    figure("success", "Success rate", 4.0, success_panel)
    figure("collisions", "Collisions (bar: mean; dots: runs)", 4.0, collisions_panel)
    return written
