"""Offline optimisation of the immune network (CMA-ES, ``immunav train``), judged on runs it never saw.

Protocol (fixed before the figures were looked at; ``docs/training.md``): primitive behaviours, wheel dynamics,
default noise. Training pool: seeds 1000–1099 of ``one-door-v0`` and ``cluttered-v0``; a candidate's fitness is
the mean run L_f of runs of ``--cycles`` (3) cycles, each cycle capped at ``--train-time-limit`` (60) s while
training; each generation draws ``--batch`` (5) seeds from the pool, the same for every candidate (common random
numbers); ``--popsize`` (8) × ``--generations`` (8) candidates; the final choice (start, best seen, final mean) is
scored on the first ``--select`` (20) pool seeds. Held out: seeds 0–``--holdout-seeds``−1 (100) of
``one-door-v0``, ``two-door-v0``, ``two-room-v0`` and the stall-prone variants, single passes at the full 1000 s.

Rows: the hand-designed mapping; optimised from naive (the paratope; a naive mapping has no idiotope);
optimised from hand (the paratope, with the hand-designed idiotope terms on); the same with on-line reinforcement
on (the two-timescale scheme; held-out runs are single passes, so here it learns within each episode only);
optimised from hand with the idiotope terms off (the paratope, ``idiotope=false``: the same parameters and the
same budget as the row with them on, so each side of the ablation gets its own best mapping). Per row and scenario: cycles passed (95 % Wilson), mean time per pass, collisions, mean L_f with a 95 %
t-interval, and a two-sided Mann–Whitney p-value of L_f against the hand-designed mapping.

Targets: optimised from naive reaches at least the hand-designed L_f on held-out ``one-door-v0`` (within its
interval or better); the best optimised mapping passes >= 98 % with <= 0.05 collisions per episode on every
held-out scenario ("best" chosen by its training-set fitness, not on the held-out runs). Speed: candidate
evaluations per wall second of a small fixed training on a warmed pool of 1 and of 2 workers (its final choice
included), beside the machine's own two-process yardstick (``benchmarks/parallel.py``), and the experiment's wall
time.

    python benchmarks/offline.py [--popsize 8] [--generations 8] [--holdout-seeds 100] [--state-dir DIR] [--json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from immunav.agents.idiotypic import default_mapping
from immunav.agents.idiotypic.training import TrainSettings, evaluate_mapping, judged_cells, train
from immunav.framework import Protocol, SimConfig
from immunav.framework.batch import make_executor, progress_bar, sim_config_to_dict
from immunav.framework.batch.summary import markdown_table

TRAIN_SCENARIOS = ("one-door-v0", "cluttered-v0")
HELD_OUT = (
    "one-door-v0",
    "two-door-v0",
    "two-room-v0",
    "corner-door-v0",
    "deep-jambs-v0",
    "dead-end-v0",
    "one-door-anywhere-v0",
)
TARGETS = {"naive_reaches_hand_on_one_door": True, "best_pass_rate": 0.98, "best_collisions": 0.05}


def _settings(
    init: str,
    optimise: str,
    popsize: int,
    generations: int,
    batch: int,
    select: int,
    time_limit: float,
    arbiter_options: dict[str, Any] | None = None,
    cycles: int = 3,
) -> TrainSettings:
    return TrainSettings(
        optimise=optimise,
        init=init,
        popsize=popsize,
        generations=generations,
        seed=0,
        scenarios=TRAIN_SCENARIOS,
        seeds=tuple(range(1000, 1100)),
        batch=batch,
        select=select,
        arbiter_options=arbiter_options or {},
        sim=sim_config_to_dict(SimConfig(protocol=Protocol(time_limit=time_limit, cycles=cycles))),
    )


def yardstick() -> float:
    spec = importlib.util.spec_from_file_location("parallel", Path(__file__).with_name("parallel.py"))
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod.yardstick(2) / mod.yardstick(1)


def speed(workers: tuple[int, ...] = (1, 2)) -> dict[str, Any]:
    """Candidate evaluations per wall second of the same small training on a warmed pool of 1 and of 2 workers."""
    s = _settings("hand", "paratope", 4, 2, 5, 5, 60.0)
    rows = []
    for w in workers:
        with tempfile.TemporaryDirectory() as tmp, make_executor("process", w) as ex:
            train(_settings("hand", "paratope", 2, 1, 2, 2, 60.0), Path(tmp) / "warm.state", executor=ex)
            t0 = time.perf_counter()
            train(s, Path(tmp) / "s.state", executor=ex)
            wall = time.perf_counter() - t0
        evals = s.popsize * s.generations
        rows.append(
            {"workers": w, "evaluations": evals, "wall_s": round(wall, 2), "evaluations_per_s": round(evals / wall, 3)}
        )
    return {
        "rows": rows,
        "speedup": round(rows[-1]["evaluations_per_s"] / rows[0]["evaluations_per_s"], 2),
        "machine_speedup": round(yardstick(), 2),
    }


def run(
    popsize: int = 8,
    generations: int = 8,
    batch: int = 5,
    select: int = 20,
    time_limit: float = 60.0,
    holdout_seeds: int = 100,
    workers: int | None = None,
    state_dir: str | Path | None = None,
    measure_speed: bool = True,
    progress: bool = False,
) -> dict[str, Any]:
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(state_dir or tmp)
        where.mkdir(parents=True, exist_ok=True)
        plan = {
            "optimised from naive": _settings("naive", "paratope", popsize, generations, batch, select, time_limit),
            "optimised from hand": _settings("hand", "paratope", popsize, generations, batch, select, time_limit),
            "optimised, idiotope off": _settings(
                "hand", "paratope", popsize, generations, batch, select, time_limit, {"idiotope": False}
            ),
        }
        trained, training = {}, {}
        bar = progress_bar(len(plan) * generations + 5, "offline", enabled=progress, unit="step")
        for name, s in plan.items():
            state = where / (name.replace(" ", "_").replace(",", "") + ".state")
            t0 = time.perf_counter()

            def shown(r: dict[str, Any], n: str = name) -> None:
                bar.set_postfix_str(f"{n}: best {r['best']:.4g}")
                bar.update(1)

            with make_executor("process", workers) as ex:
                res = train(s, state, resume=state.exists(), executor=ex, on_generation=shown)
            trained[name] = res
            training[name] = {
                "wall_s": round(time.perf_counter() - t0, 1),
                "start_fitness": res.start_fitness,
                "best_fitness": res.best_fitness,
                "history": [{k: r[k] for k in ("generation", "best", "mean")} for r in res.history],
            }
    hand = default_mapping("primitive")
    base = plan["optimised from hand"]
    rows = {
        "hand-designed": (hand, base, False),
        "optimised from naive": (trained["optimised from naive"].best, plan["optimised from naive"], False),
        "optimised from hand": (trained["optimised from hand"].best, base, False),
        "optimised from hand + online reinforcement": (trained["optimised from hand"].best, base, True),
        "optimised, idiotope off": (trained["optimised, idiotope off"].best, plan["optimised, idiotope off"], False),
    }
    judge = sim_config_to_dict(SimConfig())
    seeds = list(range(holdout_seeds))
    held: dict[str, dict[str, Any]] = {}
    with make_executor("process", workers) as ex:
        for name, (mapping, s, learn) in rows.items():
            bar.set_postfix_str(f"judging {name}")
            held[name] = evaluate_mapping(mapping, s, HELD_OUT, seeds, ex, learn=learn, sim=judge)
            bar.update(1)
    bar.close()
    from scipy.stats import mannwhitneyu

    for by in held.values():
        for scen, b in by.items():
            x, y = b["fitness"], held["hand-designed"][scen]["fitness"]
            b["mann_whitney_p_vs_hand"] = 1.0 if x == y else float(mannwhitneyu(x, y, alternative="two-sided").pvalue)
    out: dict[str, Any] = {
        "popsize": popsize,
        "generations": generations,
        "batch": batch,
        "select": select,
        "train_time_limit_s": time_limit,
        "holdout_seeds": holdout_seeds,
        "training": training,
        "held_out": {
            n: {s: {k: v for k, v in b.items() if k != "fitness"} for s, b in by.items()} for n, by in held.items()
        },
    }
    one = held["optimised from naive"]["one-door-v0"]
    hand_one = held["hand-designed"]["one-door-v0"]
    best_name = max(trained, key=lambda n: trained[n].best_fitness)  # by the training set, not the held-out runs
    best = held[best_name]
    out["best_optimised"] = best_name
    out["targets"] = {
        "naive_reaches_hand_on_one_door": bool(one["mean_fitness"] >= hand_one["fitness_ci"][0]),
        "best_passes_98_everywhere": all(b["pass_rate"] >= TARGETS["best_pass_rate"] for b in best.values()),
        "best_collisions_005_everywhere": all(
            b["collisions_per_run"] <= TARGETS["best_collisions"] for b in best.values()
        ),
    }
    out["experiment_wall_s"] = round(time.perf_counter() - t_start, 1)
    if measure_speed:
        out["speed"] = speed()
    return out


def format_result(res: dict[str, Any]) -> str:
    lines = [
        f"training: popsize {res['popsize']} x {res['generations']} generations, {res['batch']} seeds x "
        f"{len(TRAIN_SCENARIOS)} scenarios per generation, final choice on {res['select']} seeds, cycles capped "
        f"at {res['train_time_limit_s']:.0f} s"
    ]
    for name, t in res["training"].items():
        lines.append(
            f"  {name}: training-set L_f {t['start_fitness']:.4g} -> {t['best_fitness']:.4g} ({t['wall_s']:.0f} s)"
        )
    head = [
        "held out",
        "mapping",
        "passed (95 % CI)",
        "time per pass",
        "collisions/ep",
        "mean L_f (95 % CI)",
        "p vs hand",
    ]
    body = []
    for scen in HELD_OUT:
        for name, by in res["held_out"].items():
            b = by[scen]
            body.append(
                [
                    scen if name == "hand-designed" else "",
                    name,
                    *judged_cells(b),
                    "" if name == "hand-designed" else f"{b['mann_whitney_p_vs_hand']:.3g}",
                ]
            )
    lines += [f"\nheld-out seeds 0–{res['holdout_seeds'] - 1}, single passes at 1000 s", markdown_table(head, body)]
    lines.append(f"best optimised row: {res['best_optimised']}")
    lines.append("targets: " + ", ".join(f"{k} {'met' if v else 'NOT met'}" for k, v in res["targets"].items()))
    if "speed" in res:
        sp = res["speed"]
        lines.append(
            "speed: "
            + ", ".join(f"{r['workers']} worker(s) {r['evaluations_per_s']:.2f} evaluations/s" for r in sp["rows"])
            + f"; {sp['speedup']:.2f}x (the machine's two-process yardstick: {sp['machine_speedup']:.2f}x)"
        )
    lines.append(f"experiment wall time: {res['experiment_wall_s'] / 60:.1f} min")
    return "\n".join(lines)


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--popsize", type=int, default=8)
    ap.add_argument("--generations", type=int, default=8)
    ap.add_argument("--batch", type=int, default=5)
    ap.add_argument("--select", type=int, default=20)
    ap.add_argument("--train-time-limit", type=float, default=60.0)
    ap.add_argument("--holdout-seeds", type=int, default=100)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--state-dir", type=Path, default=None, help="keep the training states here (resumable)")
    ap.add_argument("--no-speed", action="store_true", help="skip the 1-vs-2-worker speed measurement")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.popsize < 2 or a.generations < 1 or a.holdout_seeds < 2:
        ap.error("need --popsize >= 2, --generations >= 1 and --holdout-seeds >= 2")
    res = run(
        a.popsize,
        a.generations,
        a.batch,
        a.select,
        a.train_time_limit,
        a.holdout_seeds,
        a.workers,
        a.state_dir,
        not a.no_speed,
        progress=not a.json,  # and only on a terminal (progress_bar)
    )
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
