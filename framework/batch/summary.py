"""Statistics of runs: one summary for ``immunav run``, ``immunav bench`` and ``benchmarks/compare.py``, and
pairwise tests between arbiters.

A row is one *run* of the paper's protocol (a single pass is a run of one cycle). :func:`summarise_runs` gives,
for any set of runs (their metrics dicts), the fields of :class:`GroupSummary`; every front end prints those
same fields, so a name means one thing everywhere (docs/batch.md, "Summary"):

- ``mean_time_s``, ``median_time_s``: of the runs' simulated time ``time_s``: the sum of its cycles' times, a
  passed cycle its time to pass, a failed one the time limit, a last cycle cut by a run's budget the time it
  lasted. For single passes, the mean episode time with a failure counted at the time limit.
- ``mean_pass_time_s``, ``median_pass_time_s``: of the time to pass of the cycles that passed (None if none).
- ``success_rate`` (with its 95 % Wilson score interval ``success_low``…``success_high``): cycles passed over
  cycles ended (the cycles of one run are not independent, so with many per run read it as descriptive).
- ``collisions_per_run``, ``total_collisions``, ``mean_fitness`` (the runs' L_f, paper eq. 1), ``stuck_s_per_run``.

Pairwise, within one scenario and settings: two-sided Mann–Whitney U on the simulated time of every run and on
L_f, with Holm-adjusted p-values over all the pairs and both measures.
"""

from __future__ import annotations

import csv
import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from itertools import combinations
from pathlib import Path
from typing import Any

from ..validation import atomic_write

__all__ = [
    "GroupSummary",
    "PairTest",
    "cycles_of",
    "paired_wilcoxon",
    "summarise",
    "summarise_runs",
    "pairwise",
    "wilson_interval",
    "format_table",
    "format_pairs",
    "markdown_table",
    "write_csv",
]


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """The Wilson score interval for a binomial proportion (95 % by default)."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact at the bounds, not 1 - 1e-16
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)


@dataclass(frozen=True)
class GroupSummary:
    """The summary of a set of runs (see the module docstring for what each figure is)."""

    arbiter: str
    scenario: str
    settings: str
    runs: int
    cycles: int  # cycles that ended (passed or failed at the limit)
    passes: int  # cycles passed
    success_rate: float  # passes / cycles
    success_low: float
    success_high: float
    mean_time_s: float  # of the runs' simulated time (a failed cycle counts its time limit)
    median_time_s: float
    mean_pass_time_s: float | None  # of the cycles that passed
    median_pass_time_s: float | None
    collisions_per_run: float
    total_collisions: int
    mean_fitness: float  # of the runs' L_f
    stuck_s_per_run: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class PairTest:
    scenario: str
    settings: str
    a: str
    b: str
    measure: str  # "time" or "fitness"
    n_a: int
    n_b: int
    u: float
    p: float
    p_holm: float


def _groups(rows: Iterable[Any]) -> dict[tuple[str, str, str], list[dict[str, Any]]]:
    out: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[(r.arbiter, r.scenario, r.settings)].append(r.metrics)
    return dict(out)


def cycles_of(m: dict[str, Any]) -> list[dict[str, Any]]:
    """The ended cycles of a run's metrics (a row stored before runs existed is one cycle)."""
    return [c for c in m.get("per_cycle", [m]) if not c.get("cut")]


def summarise_runs(
    metrics: Iterable[dict[str, Any]], arbiter: str = "", scenario: str = "", settings: str = ""
) -> GroupSummary:
    """The :class:`GroupSummary` of runs given by their metrics dicts (``RunMetrics.as_dict()``, a stored row's
    ``metrics``); at least one run."""
    ms = list(metrics)
    if not ms:
        raise ValueError("no runs to summarise")
    cycles = [c for m in ms for c in cycles_of(m)]
    n, k = len(cycles), sum(bool(c["passed"]) for c in cycles)
    passes = [c["time_s"] for c in cycles if c["passed"]]
    times = [m["time_s"] for m in ms]
    lo, hi = wilson_interval(k, n)
    return GroupSummary(
        arbiter,
        scenario,
        settings,
        len(ms),
        n,
        k,
        k / n if n else 0.0,
        lo,
        hi,
        statistics.fmean(times),
        statistics.median(times),
        statistics.fmean(passes) if passes else None,
        statistics.median(passes) if passes else None,
        statistics.fmean(m["collisions"] for m in ms),
        sum(m["collisions"] for m in ms),
        statistics.fmean(m["fitness"] for m in ms),
        statistics.fmean(m.get("stuck_s", 0.0) for m in ms),
    )


def summarise(rows: Iterable[Any]) -> list[GroupSummary]:
    """One :class:`GroupSummary` per (arbiter, scenario, settings) of the stored rows, sorted by scenario."""
    out = [summarise_runs(ms, arb, scen, settings) for (arb, scen, settings), ms in _groups(rows).items()]
    return sorted(out, key=lambda g: (g.scenario, g.settings, g.arbiter))


def paired_wilcoxon(a: Sequence[float], b: Sequence[float]) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired samples (scipy); 1.0 when every pair is equal."""
    from scipy.stats import wilcoxon

    if all(x == y for x, y in zip(a, b)):
        return 1.0
    return float(wilcoxon(a, b).pvalue)


def _holm(ps: Sequence[float]) -> list[float]:
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    adj = [1.0] * len(ps)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        adj[i] = running
    return adj


def pairwise(rows: Iterable[Any]) -> list[PairTest]:
    """Mann–Whitney U between every two arbiters of one scenario and settings, on time and on fitness."""
    from scipy.stats import mannwhitneyu

    groups = _groups(rows)
    raw: list[tuple[str, str, str, str, str, int, int, float, float]] = []
    by_cond: dict[tuple[str, str], list[str]] = defaultdict(list)
    for arb, scen, settings in sorted(groups):
        by_cond[(scen, settings)].append(arb)
    for (scen, settings), arbs in by_cond.items():
        for a, b in combinations(arbs, 2):
            ma, mb = groups[(a, scen, settings)], groups[(b, scen, settings)]
            for measure, key in (("time", "time_s"), ("fitness", "fitness")):
                xa, xb = [m[key] for m in ma], [m[key] for m in mb]
                if len(set(xa) | set(xb)) == 1:  # all equal: no evidence of a difference
                    u, p = len(xa) * len(xb) / 2, 1.0
                else:
                    res = mannwhitneyu(xa, xb, alternative="two-sided")
                    u, p = float(res.statistic), float(res.pvalue)
                raw.append((scen, settings, a, b, measure, len(xa), len(xb), u, p))
    adj = _holm([r[-1] for r in raw])
    return [PairTest(*r, p_holm=h) for r, h in zip(raw, adj)]


def _fmt_time(t: float | None) -> str:
    return "-" if t is None else f"{t:.1f} s"


def format_table(groups: Sequence[GroupSummary]) -> str:
    """A Markdown table, one line per group."""
    head = [
        "scenario",
        "settings",
        "arbiter",
        "runs",
        "cycles",
        "passed",
        "95 % CI",
        "time to pass",
        "median",
        "mean time",
        "collisions/run",
        "mean L_f",
    ]
    body = [
        [
            g.scenario,
            g.settings,
            g.arbiter,
            str(g.runs),
            str(g.cycles),
            f"{100 * g.success_rate:.1f} %",
            f"{100 * g.success_low:.1f}–{100 * g.success_high:.1f} %",
            _fmt_time(g.mean_pass_time_s),
            _fmt_time(g.median_pass_time_s),
            _fmt_time(g.mean_time_s),
            f"{g.collisions_per_run:.2f}",
            f"{g.mean_fitness:.3e}",
        ]
        for g in groups
    ]
    return markdown_table(head, body)


def format_pairs(tests: Sequence[PairTest]) -> str:
    head = ["scenario", "settings", "a", "b", "measure", "U", "p", "p (Holm)"]
    body = [[t.scenario, t.settings, t.a, t.b, t.measure, f"{t.u:.1f}", f"{t.p:.3g}", f"{t.p_holm:.3g}"] for t in tests]
    return markdown_table(head, body)


def markdown_table(head: list[str], body: list[list[str]]) -> str:
    """A Markdown table with padded columns (the benchmarks' and commands' tables)."""
    widths = [max(len(h), *(len(r[i]) for r in body)) if body else len(h) for i, h in enumerate(head)]
    line = lambda cells: "| " + " | ".join(c.ljust(w) for c, w in zip(cells, widths)) + " |"  # noqa: E731
    return "\n".join([line(head), "|" + "|".join("-" * (w + 2) for w in widths) + "|", *map(line, body)])


def write_csv(path: str | Path, items: Sequence[Any]) -> None:
    """Dataclass rows (summaries or tests) to CSV, one column per field; written whole or not at all
    (:func:`~immunav.framework.validation.atomic_write`: a failure is an ``InputError`` naming ``path``)."""
    with atomic_write(Path(path), "w", what="CSV file", newline="") as fh:
        if not items:
            return
        w = csv.DictWriter(fh, fieldnames=list(asdict(items[0])))
        w.writeheader()
        w.writerows(asdict(i) for i in items)
