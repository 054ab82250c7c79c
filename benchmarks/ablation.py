"""Where can the network earn its name? Idiotope on/off × learning on/off, in rooms that stall a robot.

Protocol (fixed before the figures were looked at): primitive behaviours, wheel dynamics, default noise; in each
scenario the same ``--seeds`` (30) seeds for every cell (paired), each a run of ``--cycles`` (10) cycles. Cells:
the idiotypic arbiter with its antibody–antibody terms on or off (``idiotope=false``: antigen stimulation only)
and its on-line reinforcement on or off. Scenarios: ``one-door-v0`` (the paper's room), ``cluttered-v0``, and the
stall-prone variants ``corner-door-v0``, ``deep-jambs-v0``, ``dead-end-v0``, ``one-door-anywhere-v0``.

Per cell: cycles passed, mean time per pass, collisions per run, mean run L_f, time spent stuck per run, and the
share of decisions in which the idiotope terms changed the winner (overall and while stuck; idiotope-on cells).
A fifth cell, ``lookup``, reads the same mapping as a table (the argmax of the antigens' paratope stimulation at
each decision, no dynamics, no learning): the control for what the network's dynamics add.
Per scenario, two-sided paired Wilcoxon signed-rank tests (scipy) on run L_f: idiotope on vs off (with and without
learning), learning on vs off (with and without the idiotope), and the network (idiotope on, no learning) vs lookup.

    python benchmarks/ablation.py [--seeds 30] [--cycles 10] [--scenarios ...] [--db ablation.sqlite] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

from immunav.framework import Protocol, SimConfig
from immunav.framework.batch import plan_jobs, run_jobs, summarise
from immunav.framework.batch.summary import markdown_table, paired_wilcoxon

SCENARIOS = ("one-door-v0", "cluttered-v0", "corner-door-v0", "deep-jambs-v0", "dead-end-v0", "one-door-anywhere-v0")
CELLS = {
    ("on", "off"): "idiotypic",
    ("off", "off"): "idiotypic:idiotope=false",
    ("on", "on"): "idiotypic:learn=true",
    ("off", "on"): "idiotypic:idiotope=false,learn=true",
    ("lookup", "off"): "lookup",
}
COMPARISONS = (
    ("idiotope on vs off, no learning", ("on", "off"), ("off", "off")),
    ("idiotope on vs off, learning", ("on", "on"), ("off", "on")),
    ("learning on vs off, idiotope on", ("on", "on"), ("on", "off")),
    ("learning on vs off, idiotope off", ("off", "on"), ("off", "off")),
    ("network vs lookup, no learning", ("on", "off"), ("lookup", "off")),
)


def _weighted(stats: list[dict[str, Any]], share: str, count: str) -> float | None:
    n = sum(s.get(count, 0) for s in stats)
    return sum(s[share] * s[count] for s in stats if s.get(count)) / n if n else None


def run(
    seeds: int = 30,
    cycles: int = 10,
    scenarios: tuple[str, ...] = SCENARIOS,
    workers: int | None = None,
    db: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    cfg = SimConfig(protocol=Protocol(cycles=cycles))
    plan = [
        (scen, cell, plan_jobs([spec], [scen], list(range(seeds)), cfg))
        for scen in scenarios
        for cell, spec in CELLS.items()
    ]
    stored = run_jobs([j for *_x, js in plan for j in js], db, workers, progress=progress)
    out: dict[str, Any] = {"seeds": seeds, "cycles": cycles, "scenarios": {}}
    for k, (scen, cell, _jobs) in enumerate(plan):
        rows = stored[k * seeds : (k + 1) * seeds]
        g = summarise(rows)[0]
        stats = [r.metrics.get("arbiter_stats", {}) for r in rows]
        block = out["scenarios"].setdefault(scen, {"cells": {}, "tests": []})
        label = "lookup (no dynamics)" if cell[0] == "lookup" else "idiotope {}, learning {}".format(*cell)
        block["cells"][label] = {
            "idiotope": cell[0],
            "learning": cell[1],
            "cycles": g.cycles,
            "passes": g.passes,
            "pass_rate": g.success_rate,
            "mean_pass_time_s": g.mean_pass_time_s,
            "collisions_per_run": g.collisions_per_run,
            "mean_fitness": g.mean_fitness,
            "stuck_s_per_run": g.stuck_s_per_run,
            "idiotope_changed_share": _weighted(stats, "changed_share", "decisions") if cell[0] == "on" else None,
            "differs_argmax_share": _weighted(stats, "differs_argmax_share", "decided"),
            "idiotope_changed_share_stuck": (
                _weighted(stats, "changed_stuck_share", "stuck_decisions") if cell[0] == "on" else None
            ),
            "fitness": [r.metrics["fitness"] for r in rows],
        }
    for block in out["scenarios"].values():
        cells = {(c["idiotope"], c["learning"]): c for c in block["cells"].values()}
        for name, x, y in COMPARISONS:
            a, b = cells[x]["fitness"], cells[y]["fitness"]
            block["tests"].append(
                {
                    "comparison": name,
                    "mean_fitness_a": statistics.fmean(a),
                    "mean_fitness_b": statistics.fmean(b),
                    "wilcoxon_p": paired_wilcoxon(a, b),
                    "a_better_runs": sum(p > q for p, q in zip(a, b)),
                    "b_better_runs": sum(p < q for p, q in zip(a, b)),
                }
            )
    return out


def format_result(res: dict[str, Any]) -> str:
    lines = [f"{res['seeds']} paired seeds per cell, runs of {res['cycles']} cycles, primitive behaviours"]
    for scen, block in res["scenarios"].items():
        head = [
            "cell",
            "passed",
            "time per pass",
            "collisions/run",
            "mean run L_f",
            "stuck s/run",
            "idiotope changed (all; stuck)",
        ]
        body = []
        for name, c in block["cells"].items():
            tp = "-" if c["mean_pass_time_s"] is None else f"{c['mean_pass_time_s']:.1f} s"
            ch = "-"
            if c["idiotope_changed_share"] is not None:
                st = c["idiotope_changed_share_stuck"]
                ch = f"{100 * c['idiotope_changed_share']:.2f} %; " + ("-" if st is None else f"{100 * st:.2f} %")
            body.append(
                [
                    name,
                    f"{c['passes']}/{c['cycles']}",
                    tp,
                    f"{c['collisions_per_run']:.2f}",
                    f"{c['mean_fitness']:.4f}",
                    f"{c['stuck_s_per_run']:.1f}",
                    ch,
                ]
            )
        tests = [
            [
                t["comparison"],
                f"{t['mean_fitness_a']:.4f} vs {t['mean_fitness_b']:.4f}",
                f"{t['a_better_runs']}/{t['b_better_runs']}",
                f"{t['wilcoxon_p']:.3g}",
            ]
            for t in block["tests"]
        ]
        lines += [
            f"\n{scen}",
            markdown_table(head, body),
            "",
            markdown_table(["paired test (run L_f)", "mean a vs b", "runs a better / b better", "Wilcoxon p"], tests),
        ]
    return "\n".join(lines)


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--cycles", type=int, default=10)
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--db", type=Path, default=None, help="keep the runs in this SQLite file (resumable)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.seeds < 2 or a.cycles < 1:
        ap.error(f"need --seeds >= 2 and --cycles >= 1, got {a.seeds}, {a.cycles}")
    res = run(a.seeds, a.cycles, tuple(a.scenarios), a.workers, a.db, progress=not a.json and sys.stderr.isatty())
    for block in res["scenarios"].values():
        for c in block["cells"].values():
            del c["fitness"]
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
