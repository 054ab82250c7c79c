"""Compare arbiters on the same seeds: success, time, collisions, the paper's fitness, single passes.

Rows are arbiter specs ``id[:key=value,...]``; the defaults are the baselines ``random`` (uniform over all 12
behaviours) and ``random-stimulated`` (uniform among the behaviours the present antigens stimulate), the
``lookup`` (the network's mapping as a table: the argmax of the antigens' paratope stimulation, no dynamics), the
``idiotypic`` network and its ablation ``idiotypic:idiotope=false`` (antigen stimulation only), ``subsumption``,
when the example plugin is installed (``pip install ./examples/wall_follower``) ``wall-follower``, and ``policy``,
the shipped PPO policy (a policy that never passes costs 1000 simulated seconds a seed: the slowest row). Every
row runs seeds ``0 .. N-1`` of each scenario, one single pass each, on worker processes. The figures are those
of ``immunav run`` and ``immunav bench`` (``summarise_runs``, docs/batch.md): ``time to pass`` is the mean over
the episodes that passed (``mean_pass_time_s``); ``mean time`` (``mean_time_s``) and ``median`` count a failed
episode at the time limit (1000 s). A trained policy is a row like any other: ``policy:model=FILE`` plays
another (docs/envs.md). ``vs rs``
compares with ``random-stimulated`` on the same seeds and noise: the row's mean time to pass over its (and, in
the JSON, the same with failures at the limit), and the row's mean L_f over its. For the idiotypic network, ``changed`` is the share of decisions in which the
antibody–antibody terms changed the winner (``eff.``: of those whose choice took effect).

    python benchmarks/compare.py [--seeds 100] [--behaviours primitive|assisted] [--heavy] [--json]
                                 [--scenarios one-door-v0 deep-jambs-v0 ... | --scenarios all] [--workers N]

``--heavy`` adds every non-random row again under heavier noise (laser σ 0.02 m, 20 % wheel-speed noise).
Targets, primitive behaviours, default noise, ``one-door-v0``: idiotypic >= 95 % passed, <= 0.2 collisions per
episode, mean time to pass <= 1/2 of random-stimulated's, mean L_f >= 1.5x its; the script prints whether they
hold.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from typing import Any

from immunav.framework import BEHAVIOUR_SETS, SimConfig, WorldConfig, arbiters, scenarios
from immunav.framework.batch import parse_spec, plan_jobs, run_jobs
from immunav.framework.batch.summary import markdown_table, summarise_runs
from immunav.framework.cli.options import non_negative_float, positive_int

DEFAULT_ROWS = (
    "random",
    "random-stimulated",
    "lookup",
    "idiotypic",
    "idiotypic:idiotope=false",
    "subsumption",
    "wall-follower",
    "policy",
)
OPTIONAL_ROWS = {"wall-follower": "pip install ./examples/wall_follower"}  # third-party: skipped if missing
HEAVY = {"laser_noise": 0.02, "wheel_noise": 0.2}
BASELINE = "random-stimulated"
TARGETS = {"success_rate": 0.95, "collisions_per_episode": 0.2, "time_ratio_vs_rs": 0.5, "fitness_ratio_vs_rs": 1.5}


def sim_config(
    behaviours: str = "primitive", laser_noise: float | None = None, wheel_noise: float | None = None
) -> SimConfig:
    world = WorldConfig()
    if laser_noise is not None:
        world = replace(world, laser=replace(world.laser, noise_std=laser_noise))
    if wheel_noise is not None:
        world = replace(world, wheel_noise=wheel_noise)
    return SimConfig(world=world, behaviour_set=behaviours)


def default_rows() -> tuple[str, ...]:
    """DEFAULT_ROWS without the optional third-party rows that are not installed."""
    return tuple(r for r in DEFAULT_ROWS if r not in OPTIONAL_ROWS or r in arbiters())


def _influence(stats: list[dict[str, Any]]) -> dict[str, float] | None:
    """The idiotope's share of changed winners over many runs, each share weighted by its decisions."""
    stats = [s for s in stats if s.get("decisions") and "changed_share" in s]  # the idiotypic network's
    if not stats:
        return None

    def pooled(share: str, count: str) -> float:
        n = sum(s[count] for s in stats)
        return sum(s[share] * s[count] for s in stats) / n if n else 0.0

    out = {
        "idiotope_changed_share": pooled("changed_share", "decisions"),
        "idiotope_changed_effective_share": pooled("changed_effective_share", "effective_decisions"),
    }
    if all("differs_argmax_share" in s for s in stats):
        out["differs_argmax_share"] = pooled("differs_argmax_share", "decided")
    return out


def run(
    seeds: int = 100,
    rows: tuple[str, ...] | None = None,
    scenario: str = "one-door-v0",
    behaviours: str = "primitive",
    laser_noise: float | None = None,
    wheel_noise: float | None = None,
    heavy: bool = False,
    workers: int | None = None,
    progress: bool = False,
) -> list[dict[str, Any]]:
    """One result dict per (row, noise condition); see the module docstring for the fields."""
    rows = default_rows() if rows is None else rows
    conditions = [
        (
            "default" if laser_noise is None and wheel_noise is None else "custom",
            sim_config(behaviours, laser_noise, wheel_noise),
            rows,
        )
    ]
    if heavy:
        conditions.append(
            ("heavy", sim_config(behaviours, **HEAVY), tuple(r for r in rows if parse_spec(r)[0] != "random"))
        )
    out: list[dict[str, Any]] = []
    for noise, cfg, cond_rows in conditions:
        jobs = [j for spec in cond_rows for j in plan_jobs([spec], [scenario], list(range(seeds)), cfg)]
        stored = run_jobs(jobs, workers=workers, progress=progress)
        for k, spec in enumerate(cond_rows):
            mine = stored[k * seeds : (k + 1) * seeds]
            ms = [r.metrics for r in mine]
            g = summarise_runs(ms, spec, scenario)
            row: dict[str, Any] = {
                "arbiter": spec,
                "scenario": scenario,
                "behaviours": behaviours,
                "noise": noise,
                "laser_noise": cfg.world.laser.noise_std,
                "wheel_noise": cfg.world.wheel_noise,
                "episodes": g.runs,
                "success_rate": g.success_rate,
                "success_ci": [g.success_low, g.success_high],
                "mean_time_s": g.mean_time_s,
                "median_time_s": g.median_time_s,
                "mean_pass_time_s": g.mean_pass_time_s,
                "collisions_per_episode": g.collisions_per_run,
                "mean_fitness": g.mean_fitness,
                "stuck_s_per_episode": g.stuck_s_per_run,
                "failed_seeds": [r.seed for r in mine if not r.metrics["passed"]],
                "collision_seeds": [r.seed for r in mine if r.metrics["collisions"]],
            }
            infl = _influence([m.get("arbiter_stats", {}) for m in ms])
            if infl is not None:
                row.update(infl)
            out.append(row)
    for r in out:
        base = next((b for b in out if b["noise"] == r["noise"] and b["arbiter"] == BASELINE), None)
        ok = base is not None and base["mean_pass_time_s"] and r["mean_pass_time_s"] is not None
        r["time_ratio_vs_rs"] = r["mean_pass_time_s"] / base["mean_pass_time_s"] if ok else None
        r["time_fail_limit_ratio_vs_rs"] = r["mean_time_s"] / base["mean_time_s"] if base else None
        r["fitness_ratio_vs_rs"] = r["mean_fitness"] / base["mean_fitness"] if base else None
    return out


def targets(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Whether the idiotypic row of the default noise meets the targets (None when it or the baseline is absent)."""
    r = next((r for r in rows if r["arbiter"] == "idiotypic" and r["noise"] == "default"), None)
    if r is None or r["time_ratio_vs_rs"] is None:
        return None
    return {
        "success_rate": r["success_rate"] >= TARGETS["success_rate"],
        "collisions_per_episode": r["collisions_per_episode"] <= TARGETS["collisions_per_episode"],
        "time_ratio_vs_rs": r["time_ratio_vs_rs"] <= TARGETS["time_ratio_vs_rs"],
        "fitness_ratio_vs_rs": r["fitness_ratio_vs_rs"] >= TARGETS["fitness_ratio_vs_rs"],
    }


def format_table(rows: list[dict[str, Any]]) -> str:
    head = [
        "arbiter",
        "noise",
        "passed",
        "time to pass",
        "mean time",
        "median",
        "collisions/ep",
        "mean L_f",
        "vs rs: time to pass, L_f",
        "idiotope changed winner",
    ]
    body = []
    for r in rows:
        vs = (
            f"{r['time_ratio_vs_rs']:.2f}x, {r['fitness_ratio_vs_rs']:.2f}x"
            if r["time_ratio_vs_rs"] is not None
            else "-"
        )
        ch = (
            f"{100 * r['idiotope_changed_share']:.2f} % ({100 * r['idiotope_changed_effective_share']:.2f} % eff.)"
            if "idiotope_changed_share" in r
            else "-"
        )
        tp = "-" if r["mean_pass_time_s"] is None else f"{r['mean_pass_time_s']:.1f} s"
        body.append(
            [
                r["arbiter"],
                r["noise"],
                f"{100 * r['success_rate']:.1f} %",
                tp,
                f"{r['mean_time_s']:.1f} s",
                f"{r['median_time_s']:.1f} s",
                f"{r['collisions_per_episode']:.2f}",
                f"{r['mean_fitness']:.3e}",
                vs,
                ch,
            ]
        )
    return markdown_table(head, body)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=positive_int, default=100, help="seeds 0..N-1, N >= 1 (default: 100)")
    ap.add_argument(
        "--rows",
        nargs="+",
        default=None,
        metavar="SPEC",
        help=f"arbiter specs id[:key=value,...] (default: {' '.join(DEFAULT_ROWS)})",
    )
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument(
        "--scenarios",
        nargs="+",
        metavar="ID",
        default=None,
        help="run every row on each of these scenarios ('all': every registered one); overrides --scenario",
    )
    ap.add_argument(
        "--behaviours", choices=BEHAVIOUR_SETS, default="primitive", help="behaviour set (default: %(default)s)"
    )
    ap.add_argument(
        "--laser-noise", type=non_negative_float, default=None, help="laser noise std >= 0, m (default: framework's)"
    )
    ap.add_argument(
        "--wheel-noise",
        type=non_negative_float,
        default=None,
        help="wheel-speed noise fraction >= 0 (default: framework's)",
    )
    ap.add_argument("--heavy", action="store_true", help="also run the non-random rows at laser 0.02 m, wheels 20 %%")
    ap.add_argument("--workers", type=positive_int, default=None, help="worker processes >= 1 (default: one per core)")
    ap.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    a = ap.parse_args(argv)
    specs = a.rows
    if specs is None:
        specs = list(default_rows())
        for r in sorted(set(DEFAULT_ROWS) - set(specs)):
            print(f"  skipping {r}: not installed ({OPTIONAL_ROWS[r]})", file=sys.stderr)
    names = a.scenarios or [a.scenario]
    names = scenarios().ids() if names == ["all"] else names
    results, tables = [], []
    for name in names:
        rows = run(
            a.seeds,
            tuple(specs),
            name,
            a.behaviours,
            a.laser_noise,
            a.wheel_noise,
            a.heavy,
            a.workers,
            progress=not a.json and sys.stderr.isatty(),
        )
        results += rows
        met = targets(rows)
        verdict = (
            ""
            if met is None
            else "\ntargets (idiotypic, default noise): "
            + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in met.items())
        )
        tables.append(
            f"{name}, {a.behaviours} behaviours, {a.seeds} seeds, single passes:\n{format_table(rows)}{verdict}"
        )
    print(json.dumps(results, indent=1) if a.json else "\n\n".join(tables))
    return 0


if __name__ == "__main__":
    sys.exit(main())
