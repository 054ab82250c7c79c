"""``immunav run``: run episodes, or runs of cycles, of one arbiter in one scenario and print their metrics.

immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path
from typing import Any

from ..plugins.config import parse_options
from ..plugins.registry import arbiters
from . import Command, UsageError
from .options import add_sim_arguments, make_plugins, make_simulation, positive_int, seed_number, sim_config_from_args

__all__ = ["COMMAND"]


def _configure_run(ap: argparse.ArgumentParser) -> None:
    add_sim_arguments(ap)
    ap.add_argument("--seed", type=seed_number, default=0, help="seed of the (first) episode (default: 0)")
    ap.add_argument(
        "--episodes",
        type=positive_int,
        default=1,
        metavar="N",
        help="run seeds seed .. seed+N-1 (one run of --cycles each) and print a summary (default: 1)",
    )
    ap.add_argument(
        "--json", action="store_true", help="print JSON (one object; with --episodes, one per line then the summary)"
    )
    ap.add_argument(
        "--trace",
        type=Path,
        metavar="FILE",
        help="write every decision (antigens, arbiter internals, choice) to FILE: .csv or .jsonl",
    )
    ap.add_argument("--gui", action="store_true", help="open the PyBullet GUI (needs a display)")


class _TraceWriter:
    """Writes decision records as JSON lines or CSV (columns fixed by the first record)."""

    def __init__(self, path: Path) -> None:
        if path.suffix not in (".csv", ".jsonl"):
            raise UsageError(f"--trace file must end in .csv or .jsonl, got {path.name!r}")
        try:
            self._fh = path.open("w", newline="")
        except OSError as exc:
            raise UsageError(f"cannot write trace file {str(path)!r}: {exc.strerror}") from None
        self._csv = path.suffix == ".csv"
        self._writer: csv.DictWriter | None = None

    def __call__(self, rec: dict[str, Any]) -> None:
        if not self._csv:
            self._fh.write(json.dumps(rec) + "\n")
            return
        flat = {k: (";".join(map(str, v)) if isinstance(v, (list, tuple)) else v) for k, v in rec.items()}
        if self._writer is None:
            self._writer = csv.DictWriter(self._fh, fieldnames=list(flat), extrasaction="ignore")
            self._writer.writeheader()
        self._writer.writerow(flat)

    def close(self) -> None:
        self._fh.close()


def _run(a: argparse.Namespace) -> int:
    from ..runner.episode import run_cycles

    cfg = sim_config_from_args(a)
    scen, arb = make_plugins(a)
    single = cfg.max_cycles == 1
    sim = make_simulation(scen, cfg)
    trace = _TraceWriter(a.trace) if a.trace else None
    results = []
    try:
        for seed in range(a.seed, a.seed + a.episodes):
            if seed > a.seed:  # every run starts from the arbiter as configured: nothing learnt is carried over
                arb = arbiters().create(a.arbiter, parse_options(a.arbiter_opt))

            def tagged(rec: dict[str, Any], seed: int = seed) -> None:
                trace({"seed": seed, **rec})  # type: ignore[misc]

            res = run_cycles(scen, arb, seed, cfg, trace=tagged if trace else None, sim=sim)
            m = res.metrics.as_dict()
            if res.arbiter_stats[0]:
                m["arbiter_stats"] = res.arbiter_stats[0]
            results.append(m)
            row = {"scenario": a.scenario, "arbiter": a.arbiter, "seed": seed, **m}
            if a.json:
                if a.episodes > 1:
                    print(json.dumps(row), flush=True)
            else:
                print(_format_row(row) if single else _format_run(row), flush=True)
    finally:
        sim.close()
        if trace:
            trace.close()
    if a.episodes == 1:
        if a.json:
            print(json.dumps({"scenario": a.scenario, "arbiter": a.arbiter, "seed": a.seed, **results[0]}))
        return 0
    summary = _summary(results, a)
    print(json.dumps({"summary": summary}) if a.json else _format_summary(summary, single))
    return 0


def _format_row(r: dict[str, Any]) -> str:
    status = "passed" if r["passed"] else "FAILED"
    return (
        f"seed {r['seed']:>4}  {status:<6}  time {r['time_s']:8.1f} s  collisions {r['collisions']:>3}  "
        f"path {r['path_m']:6.2f} m  L_f {r['fitness']:.3e}"
    )


def _format_run(r: dict[str, Any]) -> str:
    per = "-" if r["mean_pass_time_s"] is None else f"{r['mean_pass_time_s']:.1f} s"
    return (
        f"seed {r['seed']:>4}  passes {r['passes']:>3}/{r['cycles']:<3}  time per pass {per:>8}  collisions "
        f"{r['collisions']:>3}  run {r['time_s']:8.1f} s ({r['time_s'] / 60:.1f} min)  L_f {r['fitness']:.3e}"
    )


def _summary(results: list[dict[str, Any]], a: argparse.Namespace) -> dict[str, Any]:
    """The same summary as ``immunav bench`` and ``benchmarks/compare.py`` (:func:`~.summary.summarise_runs`)."""
    from ..batch.summary import summarise_runs

    return summarise_runs(results, a.arbiter, a.scenario).as_dict()


def _format_summary(s: dict[str, Any], single: bool = True) -> str:
    if single:
        return (
            f"summary: {s['runs']} episodes, passed {100 * s['success_rate']:.0f} %, mean time "
            f"{s['mean_time_s']:.1f} s (median {s['median_time_s']:.1f} s), collisions/episode "
            f"{s['collisions_per_run']:.2f}, mean L_f {s['mean_fitness']:.3e}"
        )
    per = "-" if s["mean_pass_time_s"] is None else f"{s['mean_pass_time_s']:.1f} s"
    return (
        f"summary: {s['runs']} runs, {s['passes']}/{s['cycles']} cycles passed "
        f"({100 * s['success_rate']:.0f} %), time per pass {per}, mean run {s['mean_time_s']:.1f} s "
        f"({s['mean_time_s'] / 60:.1f} min), collisions/run {s['collisions_per_run']:.2f}, mean L_f "
        f"{s['mean_fitness']:.3e}"
    )


COMMAND = Command("run", "run episodes (or runs of cycles) and print their metrics", _configure_run, _run)
