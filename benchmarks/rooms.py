"""The arbiter ladder: every arbiter in rooms that tell arbiters apart, with intervals and paired tests.

Every (arbiter, room) cell runs the same seeds (paired: the same start poses and noise), each a single pass at
the room's time limit (``--cycles 1``) or a run of ``--cycles K`` cycles (the paper's protocol, learning
carried across cycles). Per cell: the pass rate (of cycles) with its 95 % Wilson interval, the mean time to pass
(over the passes), the mean time with a failed cycle at the limit, collisions per episode, the mean L_f (the
paper's fitness), and for the idiotypic network the share of decisions whose winner differs from the plain
argmax of the paratope stimulation (what ``lookup`` would choose from the same antigens).

Across rooms, per arbiter: the interquartile mean (IQM) of the episode time (a failed cycle at the limit) over
every (room, seed), with a 95 % stratified bootstrap interval (seeds resampled within each room, 2000
resamples, seeded), after Agarwal et al., "Deep RL at the edge of the statistical precipice" (NeurIPS 2021).

Per room, the *reference* (``--reference``, default the first arbiter named ``idiotypic``) against every other
arbiter, paired by seed: a two-sided Wilcoxon signed-rank test on L_f and an exact McNemar test on pass/fail
(a run passes when every cycle passed), both with scipy. ``better`` names the side with the higher mean L_f
(Wilcoxon) or more passes (McNemar), ``tie`` when equal.

    python benchmarks/rooms.py [--rooms a,b,...] [--arbiters a,b:key=value,key=value,...] [--seeds 50]
                               [--first-seed 0] [--cycles 1] [--workers N] [--db rooms.sqlite] [--json]

An arbiter's options follow its name after a colon and are separated by commas, as elsewhere
(``idiotypic:idiotope=false,stall=false``): a comma-separated piece with ``=`` and no ``:`` belongs to the
arbiter before it. ``--rooms`` takes scenario ids and scenario files (``examples/scenarios/l-room.yaml``).
Design and tuning use ``--first-seed 1000``; reported tables use seeds 0–49 (``docs/idiotypic.md`` §8).
JSON: ``{"cells": [...], "iqm": [...], "tests": [...], "seeds": [...], "cycles": K}``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import Protocol, SimConfig
from immunav.framework.batch import plan_jobs, run_jobs
from immunav.framework.batch.summary import cycles_of, markdown_table, paired_wilcoxon, summarise_runs

ROOMS = (
    "one-door-v0",
    "corner-door-v0",
    "deep-jambs-v0",
    "dead-end-v0",
    "one-door-anywhere-v0",
    "cluttered-v0",
    "arena-v0",
    "maze-v0",
    "random-room-v0",
    "two-room-v0",
)
ARBITERS = (
    "random",
    "random-stimulated",
    "subsumption",
    "lookup",
    "lookup:stall=true",
    "lookup:whitbrook=true",
    "idiotypic",
    "idiotypic:idiotope=false",
    "idiotypic:memory=false",
    "idiotypic:stall=false",
    "idiotypic:learn=true",
    "policy",
    "policy:model=random-room",
)
BOOTSTRAP = 2000


def split_arbiters(text: str) -> list[str]:
    """``"a,b:k=v,k2=v2,c"`` into ``["a", "b:k=v,k2=v2", "c"]`` (a piece with ``=`` and no ``:`` is an option)."""
    out: list[str] = []
    for piece in (p.strip() for p in text.split(",")):
        if not piece:
            continue
        if "=" in piece and ":" not in piece:
            if not out:
                raise ValueError(f"option {piece!r} comes before any arbiter name")
            out[-1] += ("," if ":" in out[-1] else ":") + piece
        else:
            out.append(piece)
    return out


def iqm(values: np.ndarray) -> float:
    """The mean of the middle half of ``values`` (the 25 %–75 % trimmed mean, as Agarwal et al.)."""
    v = np.sort(np.asarray(values, dtype=float))
    n = v.size
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(v[lo:hi].mean()) if hi > lo else float(v.mean())


def stratified_iqm(by_room: list[np.ndarray], reps: int = BOOTSTRAP, seed: int = 0) -> tuple[float, float, float]:
    """IQM over every room's values pooled, and its 95 % bootstrap interval resampling within each room."""
    rng = np.random.default_rng(seed)
    point = iqm(np.concatenate(by_room))
    boot = np.empty(reps)
    for k in range(reps):
        boot[k] = iqm(np.concatenate([v[rng.integers(0, v.size, v.size)] for v in by_room]))
    lo, hi = np.percentile(boot, [2.5, 97.5])
    return point, float(lo), float(hi)


def mcnemar(a: list[bool], b: list[bool]) -> float:
    """Exact two-sided McNemar p on paired pass/fail (binomial test on the discordant pairs); 1.0 with none."""
    from scipy.stats import binomtest

    only_a = sum(x and not y for x, y in zip(a, b))
    only_b = sum(y and not x for x, y in zip(a, b))
    n = only_a + only_b
    return 1.0 if n == 0 else float(binomtest(only_a, n, 0.5).pvalue)


def _cell(spec: str, room: str, ms: list[dict[str, Any]]) -> dict[str, Any]:
    g = summarise_runs(ms, spec, room)
    stats = [m.get("arbiter_stats", {}) for m in ms]
    decided = sum(s.get("decided", 0) for s in stats)
    cell: dict[str, Any] = {
        "arbiter": spec,
        "scenario": room,
        "episodes": g.runs,
        "cycles": g.cycles,
        "passes": g.passes,
        "success_rate": g.success_rate,
        "success_ci": [g.success_low, g.success_high],
        "mean_time_s": g.mean_time_s,
        "mean_pass_time_s": g.mean_pass_time_s,
        "collisions_per_episode": g.collisions_per_run,
        "mean_fitness": g.mean_fitness,
        "failed_seeds": [m["seed"] for m in ms if not m["passed"]],
    }
    if decided:
        cell["differs_argmax_share"] = sum(s["differs_argmax_share"] * s.get("decided", 0) for s in stats) / decided
        stalled = sum(s.get("stalled_decisions", 0) for s in stats)
        cell["stalled_share"] = stalled / decided
    return cell


def _tests(room: str, ref: str, rows: dict[str, list[dict[str, Any]]]) -> list[dict[str, Any]]:
    out = []
    a_ms = rows[ref]
    for other, b_ms in rows.items():
        if other == ref:
            continue
        fa, fb = [m["fitness"] for m in a_ms], [m["fitness"] for m in b_ms]
        ma, mb = statistics.fmean(fa), statistics.fmean(fb)
        out.append(_test(room, ref, other, "wilcoxon", paired_wilcoxon(fa, fb), ma, mb))
        pa, pb = [bool(m["passed"]) for m in a_ms], [bool(m["passed"]) for m in b_ms]
        out.append(_test(room, ref, other, "mcnemar", mcnemar(pa, pb), sum(pa), sum(pb)))
    return out


def _test(room: str, a: str, b: str, test: str, p: float, va: float, vb: float) -> dict[str, Any]:
    better = "a" if va > vb else "b" if vb > va else "tie"
    return {"scenario": room, "a": a, "b": b, "test": test, "p": p, "a_value": va, "b_value": vb, "better": better}


def run(
    rooms: tuple[str, ...] = ROOMS,
    arbiters: tuple[str, ...] = ARBITERS,
    seeds: int = 50,
    first_seed: int = 0,
    cycles: int = 1,
    workers: int | None = None,
    db: str | Path | None = None,
    reference: str | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """Run the ladder (module docstring) and return its JSON-able result."""
    ref = reference or next((a for a in arbiters if a.split(":")[0] == "idiotypic"), arbiters[0])
    if ref not in arbiters:
        raise ValueError(f"the reference {ref!r} is not among the arbiters {list(arbiters)}")
    seed_list = list(range(first_seed, first_seed + seeds))
    cfg = SimConfig(protocol=Protocol(cycles=cycles))
    plan = [(room, spec, plan_jobs([spec], [room], seed_list, cfg)) for room in rooms for spec in arbiters]
    stored = run_jobs([j for *_x, js in plan for j in js], db, workers, progress=progress)
    by: dict[str, dict[str, list[dict[str, Any]]]] = {}
    k = 0
    for room, spec, jobs in plan:
        ms = []
        for row in stored[k : k + len(jobs)]:
            m = dict(row.metrics)
            m["seed"] = row.seed
            ms.append(m)
        k += len(jobs)
        by.setdefault(room, {})[spec] = ms
    cells = [_cell(spec, room, ms) for room, block in by.items() for spec, ms in block.items()]
    tests = [t for room, block in by.items() for t in _tests(room, ref, block)]
    iqms = []
    for spec in arbiters:
        times = [np.array([c["time_s"] for m in by[room][spec] for c in cycles_of(m)]) for room in rooms]
        point, lo, hi = stratified_iqm(times)
        iqms.append({"arbiter": spec, "iqm_time_s": point, "iqm_ci": [lo, hi], "rooms": len(rooms)})
    return {"seeds": seed_list, "cycles": cycles, "reference": ref, "cells": cells, "iqm": iqms, "tests": tests}


def format_result(res: dict[str, Any]) -> str:
    s = res["seeds"]
    how = "single passes" if res["cycles"] == 1 else f"runs of {res['cycles']} cycles"
    lines = [f"seeds {s[0]}-{s[-1]}, {how}"]
    head = ["arbiter", "passed (95 % CI)", "time to pass", "mean time", "collisions/ep", "mean L_f", "≠ argmax"]
    rooms = list(dict.fromkeys(c["scenario"] for c in res["cells"]))
    for room in rooms:
        body = []
        for c in (c for c in res["cells"] if c["scenario"] == room):
            lo, hi = c["success_ci"]
            tp = "-" if c["mean_pass_time_s"] is None else f"{c['mean_pass_time_s']:.1f} s"
            dif = f"{100 * c['differs_argmax_share']:.1f} %" if "differs_argmax_share" in c else "-"
            body.append(
                [
                    c["arbiter"],
                    f"{c['passes']}/{c['cycles']} ({100 * lo:.0f}–{100 * hi:.0f} %)",
                    tp,
                    f"{c['mean_time_s']:.1f} s",
                    f"{c['collisions_per_episode']:.2f}",
                    f"{c['mean_fitness']:.3e}",
                    dif,
                ]
            )
        tests = [
            [t["b"], t["test"], f"{t['a_value']:.4g} vs {t['b_value']:.4g}", f"{t['p']:.3g}", t["better"]]
            for t in res["tests"]
            if t["scenario"] == room
        ]
        lines += [f"\n{room}", markdown_table(head, body)]
        if tests:
            lines += ["", markdown_table([f"{res['reference']} (a) vs", "test", "a vs b", "p", "better"], tests)]
    body = [[r["arbiter"], f"{r['iqm_time_s']:.1f} s ({r['iqm_ci'][0]:.1f}–{r['iqm_ci'][1]:.1f})"] for r in res["iqm"]]
    lines += ["\nacross rooms", markdown_table(["arbiter", "IQM time (95 % stratified bootstrap)"], body)]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rooms", default=",".join(ROOMS), help="scenario ids or files, comma-separated")
    ap.add_argument("--arbiters", default=",".join(ARBITERS), help="arbiter specs name[:key=value,...]")
    ap.add_argument("--seeds", type=int, default=50, help="how many seeds, from --first-seed (default 50)")
    ap.add_argument("--first-seed", type=int, default=0, help="the first seed (design and tuning: >= 1000)")
    ap.add_argument("--cycles", type=int, default=1, help="cycles per run (1: single passes)")
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    ap.add_argument("--db", type=Path, default=None, help="keep the runs in this SQLite file (resumable)")
    ap.add_argument("--reference", default=None, help="the arbiter every other is tested against")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    if not 1 <= a.seeds <= 100_000 or a.first_seed < 0 or not 1 <= a.cycles <= 1000:
        ap.error(
            f"need 1 <= --seeds <= 100000, --first-seed >= 0, 1 <= --cycles <= 1000; got {a.seeds}, "
            f"{a.first_seed}, {a.cycles}"
        )
    if a.workers is not None and a.workers < 1:
        ap.error(f"--workers must be >= 1, got {a.workers}")
    try:
        arbs = tuple(split_arbiters(a.arbiters))
    except ValueError as exc:
        ap.error(str(exc))
    rooms = tuple(r.strip() for r in a.rooms.split(",") if r.strip())
    if not rooms or not arbs:
        ap.error("give at least one room and one arbiter")
    res = run(
        rooms,
        arbs,
        a.seeds,
        a.first_seed,
        a.cycles,
        a.workers,
        a.db,
        a.reference,
        progress=not a.json and sys.stderr.isatty(),
    )
    print(json.dumps(res) if a.json else format_result(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
