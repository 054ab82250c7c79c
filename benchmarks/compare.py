"""Compare arbiters on the same seeds (issue 3 §8–10): success, time, collisions, the paper's fitness.

Rows are arbiter specs ``id[:key=value,...]``; the defaults are ``random``, ``idiotypic`` and its ablation
``idiotypic:idiotope=false`` (antigen stimulation only), ``subsumption`` and, when the example plugin is installed
(``pip install ./examples/wall_follower``), ``wall-follower``. Every row runs seeds ``0 .. N-1`` of the scenario. A
failed episode counts as the time limit (1000 s). ``speedup`` is random's mean time over the row's, on the same
seeds and noise (when random ran there). For the idiotypic network, ``changed`` is the share of decisions in
which the antibody–antibody terms changed the winner (``changed_eff``: of those whose choice took effect).

    python benchmarks/compare.py [--seeds 100] [--heavy] [--laser-noise S] [--wheel-noise F] [--json]
                                 [--scenarios one-door-v0 two-room-v0 ... | --scenarios all]

``--heavy`` adds every non-random row again under the issue's heavier noise (laser σ 0.02 m, 20 % wheel-speed
noise). Targets (default noise): idiotypic >= 99 % passed, <= 0.02 collisions/episode, >= 10× faster than random;
heavy noise: >= 97 % passed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from typing import Any

from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, run_episode, scenarios
from immunav.framework.config import parse_options

DEFAULT_ROWS = ("random", "idiotypic", "idiotypic:idiotope=false", "subsumption", "wall-follower")
OPTIONAL_ROWS = {"wall-follower": "pip install ./examples/wall_follower"}  # third-party: skipped if missing
HEAVY = {"laser_noise": 0.02, "wheel_noise": 0.2}
TARGETS = {"success_rate": 0.99, "collisions_per_episode": 0.02, "speedup": 10.0, "success_rate_heavy": 0.97}


def _sim_config(laser_noise: float | None, wheel_noise: float | None) -> SimConfig:
    world = WorldConfig()
    if laser_noise is not None:
        world = replace(world, laser=replace(world.laser, noise_std=laser_noise))
    if wheel_noise is not None:
        world = replace(world, wheel_noise=wheel_noise)
    return SimConfig(world=world)


def _parse_row(spec: str) -> tuple[str, dict[str, str]]:
    name, _, opts = spec.partition(":")
    return name, parse_options([o for o in opts.split(",") if o])


def default_rows() -> tuple[str, ...]:
    """DEFAULT_ROWS without the optional third-party rows that are not installed."""
    return tuple(r for r in DEFAULT_ROWS if r not in OPTIONAL_ROWS or r in arbiters())


def run(seeds: int = 100, rows: tuple[str, ...] | None = None, scenario: str = "one-door-v0",
        laser_noise: float | None = None, wheel_noise: float | None = None, heavy: bool = False,
        progress: bool = False) -> list[dict[str, Any]]:
    """One result dict per (row, noise condition); see the module docstring for the fields."""
    rows = default_rows() if rows is None else rows
    scen = scenarios().create(scenario)
    conditions = [("default" if laser_noise is None and wheel_noise is None else "custom",
                   _sim_config(laser_noise, wheel_noise), rows)]
    if heavy:
        conditions.append(("heavy", _sim_config(**HEAVY), tuple(r for r in rows if _parse_row(r)[0] != "random")))
    out: list[dict[str, Any]] = []
    for noise, cfg, cond_rows in conditions:
        sim = Simulation(scen, 1, cfg)
        try:
            for spec in cond_rows:
                name, opts = _parse_row(spec)
                arb = arbiters().create(name, opts)
                t0 = time.perf_counter()
                ms = [run_episode(scen, arb, s, cfg, sim=sim).metrics for s in range(seeds)]
                wall = time.perf_counter() - t0
                times = [m.time_s for m in ms]
                row: dict[str, Any] = {
                    "arbiter": spec, "scenario": scenario, "noise": noise, "laser_noise": cfg.world.laser.noise_std,
                    "wheel_noise": cfg.world.wheel_noise, "episodes": seeds,
                    "success_rate": sum(m.passed for m in ms) / seeds, "mean_time_s": statistics.fmean(times),
                    "median_time_s": statistics.median(times),
                    "collisions_per_episode": statistics.fmean(m.collisions for m in ms),
                    "mean_fitness": statistics.fmean(m.fitness for m in ms), "wall_s": round(wall, 2),
                    "failed_seeds": [s for s, m in enumerate(ms) if not m.passed],
                    "collision_seeds": [s for s, m in enumerate(ms) if m.collisions]}
                infl = getattr(arb, "influence", None)
                if infl is not None and infl["decisions"]:
                    row["idiotope_changed_share"] = infl["changed_share"]
                    row["idiotope_changed_effective_share"] = infl["changed_effective_share"]
                out.append(row)
                if progress:
                    print(f"  {spec} ({noise} noise): {wall:.1f} s", file=sys.stderr, flush=True)
        finally:
            sim.close()
    base = {r["noise"]: r["mean_time_s"] for r in out if _parse_row(r["arbiter"])[0] == "random"}
    fallback = next(iter(base.values()), None)
    for r in out:
        ref = base.get(r["noise"], fallback)
        r["speedup"] = ref / r["mean_time_s"] if ref else None
        r["speedup_ref_noise"] = r["noise"] if r["noise"] in base else ("default" if ref else None)
    return out


def format_table(rows: list[dict[str, Any]]) -> str:
    head = (f"| {'arbiter':<26} | noise   | passed | mean time | median | collisions/ep | mean L_f  | speed-up "
            f"| idiotope changed winner |")
    lines = [head, "|" + "|".join("-" * (len(c)) for c in head.split("|")[1:-1]) + "|"]
    for r in rows:
        sp = f"{r['speedup']:.1f}x" if r.get("speedup") else "-"
        if "idiotope_changed_share" in r:
            ch = (f"{100 * r['idiotope_changed_share']:.2f} % ({100 * r['idiotope_changed_effective_share']:.2f} "
                  f"% eff.)")
        else:
            ch = "-"
        lines.append(f"| {r['arbiter']:<26} | {r['noise']:<7} | {100 * r['success_rate']:5.1f}% | "
                     f"{r['mean_time_s']:7.1f} s | {r['median_time_s']:4.1f} s | {r['collisions_per_episode']:13.2f} "
                     f"| {r['mean_fitness']:.3e} | {sp:>8} | {ch:<23} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="seeds 0..N-1 (default: 100)")
    ap.add_argument("--rows", nargs="+", default=None, metavar="SPEC",
                    help=f"arbiter specs id[:key=value,...] (default: {' '.join(DEFAULT_ROWS)})")
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument("--scenarios", nargs="+", metavar="ID", default=None,
                    help="run every row on each of these scenarios ('all': every registered one); overrides --scenario")
    ap.add_argument("--laser-noise", type=float, default=None, help="laser noise std, m (default: framework's)")
    ap.add_argument("--wheel-noise", type=float, default=None, help="wheel-speed noise fraction (default: framework's)")
    ap.add_argument("--heavy", action="store_true", help="also run the non-random rows at laser 0.02 m, wheels 20 %%")
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    a = ap.parse_args(argv)
    if a.seeds < 1:
        ap.error(f"--seeds must be >= 1, got {a.seeds}")
    specs = a.rows
    if specs is None:
        specs = list(default_rows())
        for r in sorted(set(DEFAULT_ROWS) - set(specs)):
            print(f"  skipping {r}: not installed ({OPTIONAL_ROWS[r]})", file=sys.stderr)
    names = a.scenarios or [a.scenario]
    names = scenarios().ids() if names == ["all"] else names
    results, tables = [], []
    for name in names:
        rows = run(a.seeds, tuple(specs), name, a.laser_noise, a.wheel_noise, a.heavy, progress=True)
        results += rows
        tables.append(f"{name}:\n{format_table(rows)}")
    print(json.dumps(results, indent=1) if a.json else "\n\n".join(tables))
    return 0


if __name__ == "__main__":
    sys.exit(main())
