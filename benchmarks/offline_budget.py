"""What a larger CMA-ES budget buys, what training in the hard rooms buys, and the two-timescale question.

Three studies of ``immunav train``'s search (``docs/training.md``), each judged on runs it never saw, with wheel
dynamics, default noise and the full time limit. The protocol below was fixed before any figure was looked at.

- **budget** (``--study budget``): CMA-ES of the paratope from a naive mapping (``--init-seed`` 0) at each of
  ``--budgets`` (64, 128, 256 candidate evaluations: popsize 8 × 8, 16, 32 generations; today's default is 64),
  trained in ``kinematic`` motion (``--train-motion``: the unicycle integration is ~4× cheaper than wheel
  dynamics, and the judgement below is at wheel dynamics, so a mapping that only works kinematically is caught),
  on the pool of ``benchmarks/offline.py`` (seeds 1000–1099 of ``one-door-v0`` and ``cluttered-v0``, runs of 3
  cycles capped at 60 s, 5 seeds per generation, common random numbers, final choice on 20 pool seeds). Held
  out: seeds 0–``--holdout-seeds``−1 of ``one-door-v0``, single passes at 1000 s; each budget's L_f against the
  hand-designed mapping's (95 % t-interval, two-sided Mann–Whitney), and the wall time of each training. Target:
  from naive, the held-out L_f reaches the hand mapping's within its interval, within 60 min of wall time.
- **hard** (``--study hard``): the same search from the *hand* mapping at the middle budget (128), trained in
  ``dead-end-v0``, ``deep-jambs-v0``, ``arena-v0`` and ``maze-v0`` (pool seeds 1000–1099, 3 seeds per room per
  generation, cycles capped at ``--hard-time-limit`` 120 s: the arena's door can be 5 m away); held out: seeds
  0–49 of the same four rooms, single passes; pass rate (Wilson) against hand's, Fisher's exact test.
- **twotimescale** (``--study twotimescale``), the question of Whitbrook, Aickelin & Garibaldi (2007): does an
  offline-optimised start plus on-line reinforcement beat either alone? Rows: online alone (the naive mapping,
  learning on), offline alone (the largest budget's mapping, learning off), both (that mapping, learning on),
  and the hand mapping with learning off and on for reference. Held out: runs of ``--cycles`` (10) cycles of
  ``one-door-v0``, seeds 0–``--runs``−1 (20), the learnt affinities carried across a run's cycles; per row the
  cycles passed, mean time per pass, collisions per run, run L_f (95 % t-interval) and Mann–Whitney p against
  "both".

    python benchmarks/offline_budget.py [--study all|budget|hard|twotimescale] [--budgets 64,128,256]
                                        [--holdout-seeds 100] [--runs 20] [--cycles 10] [--workers N]
                                        [--state-dir DIR] [--json]
    python benchmarks/offline_budget.py --export DIR/budget256.state cma_naive256.json

Each training writes the mapping it chose beside its state (``DIR/budget256.mapping.json``, ``DIR/hard.mapping.json``
with ``--state-dir DIR``), and ``--export STATE FILE`` writes it again from a finished state without running
anything: the state's final choice as every evaluation of the search and of the judgement played it (its
affinities at the 6 decimals of a mapping file; the raw vector in the state is not what was measured), for
``--arbiter-opt mapping=FILE``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from immunav.agents.idiotypic import default_mapping
from immunav.agents.idiotypic.mappings import Mapping, naive_mapping
from immunav.agents.idiotypic.training import TrainSettings, decode, encode, evaluate_mapping, judged_cells, train
from immunav.framework import Protocol, SimConfig, WorldConfig
from immunav.framework.batch import make_executor, progress_bar, sim_config_to_dict
from immunav.framework.batch.summary import markdown_table
from immunav.framework.errors import DataError, ImmunavError
from immunav.framework.validation import read_json_file

POOL = tuple(range(1000, 1100))
TRAIN_ROOMS = ("one-door-v0", "cluttered-v0")
HARD_ROOMS = ("dead-end-v0", "deep-jambs-v0", "arena-v0", "maze-v0")
POPSIZE = 8
STUDIES = ("budget", "hard", "twotimescale")


def _settings(
    init: str, generations: int, rooms: tuple[str, ...], batch: int, time_limit: float, motion: str
) -> TrainSettings:
    sim = SimConfig(world=replace(WorldConfig(), motion=motion), protocol=Protocol(time_limit=time_limit, cycles=3))
    return TrainSettings(
        optimise="paratope",
        init=init,
        popsize=POPSIZE,
        generations=generations,
        seed=0,
        scenarios=rooms,
        seeds=POOL,
        batch=batch,
        select=20,
        sim=sim_config_to_dict(sim),
    )


def _train(name: str, s: TrainSettings, where: Path, workers: int | None, bar: Any) -> tuple[Any, dict[str, Any]]:
    state = where / f"{name}.state"
    t0 = time.perf_counter()

    def shown(r: dict[str, Any]) -> None:
        bar.set_postfix_str(f"{name}: gen {r['generation']} best {r['best']:.4g}")
        bar.update(1)

    with make_executor("process", workers) as ex:
        res = train(s, state, resume=state.exists(), executor=ex, on_generation=shown)
    export_mapping(state, where / f"{name}.mapping.json")
    info = {
        "evaluations": s.popsize * s.generations,
        "wall_s": round(time.perf_counter() - t0, 1),
        "start_fitness": res.start_fitness,
        "best_fitness": res.best_fitness,
        "history": [{k: r[k] for k in ("generation", "best", "mean")} for r in res.history],
    }
    return res, info


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def export_mapping(state_path: str | Path, out: str | Path) -> Mapping:
    """Write the mapping a finished training state chose (its final pick) to ``out``, as its evaluations played it."""
    state = read_json_file(state_path, "training state")
    final = state.get("final") if isinstance(state, dict) else None
    if not isinstance(final, dict) or not isinstance(state.get("settings"), dict) or "start" not in state:
        raise DataError(f"{state_path}: not a finished training state (no final choice); let the training end first")
    start = Mapping.from_dict(state["start"], f"{state_path}: start")
    optimise, vector = state["settings"].get("optimise"), final.get("vector")
    if optimise not in ("paratope", "idiotope", "both"):
        raise DataError(f"{state_path}: settings.optimise must be paratope, idiotope or both, got {optimise!r}")
    dims = len(encode(start, optimise))
    if not (isinstance(vector, list) and len(vector) == dims and all(_finite(v) for v in vector)):
        raise DataError(f"{state_path}: final.vector must be {dims} finite numbers")
    # Every evaluation of the search and of the judgement played ``Mapping.to_dict()`` of its candidate (the
    # affinities at 6 decimals), so that, not the raw vector, is the mapping that was measured.
    d = decode(vector, start, optimise).to_dict()
    d["description"] = (
        f"CMA-ES ({state['settings'].get('init')} start), the {final.get('pick')} of {Path(state_path).name}"
    )
    d["provenance"] = {
        "made_by": "benchmarks/offline_budget.py",
        "pick": final.get("pick"),
        "scores": final.get("scores"),
    }
    d["provenance"]["settings"] = state["settings"]
    mapping = Mapping.from_dict(d, str(out))
    mapping.save(out)
    return mapping


def _judge(mapping: Any, s: TrainSettings, rooms: tuple[str, ...], seeds: list[int], workers: int | None, **kw: Any):
    with make_executor("process", workers) as ex:
        return evaluate_mapping(mapping, s, rooms, seeds, ex, **kw)


def _mw(x: list[float], y: list[float]) -> float:
    from scipy.stats import mannwhitneyu

    return 1.0 if x == y else float(mannwhitneyu(x, y, alternative="two-sided").pvalue)


def _strip(b: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in b.items() if k != "fitness"}


def budget_study(budgets: list[int], holdout_seeds: int, motion: str, workers: int | None, where: Path, bar: Any):
    """Train from naive at each budget; judge each and the hand mapping on held-out one-door-v0."""
    judge = sim_config_to_dict(SimConfig())
    seeds = list(range(holdout_seeds))
    rows: dict[str, Any] = {}
    base = _settings("naive", 1, TRAIN_ROOMS, 5, 60.0, motion)
    hand = _judge(default_mapping("primitive"), base, ("one-door-v0",), seeds, workers, sim=judge)["one-door-v0"]
    mappings = {}
    for b in budgets:
        s = replace(base, generations=b // POPSIZE)
        res, info = _train(f"budget{b}", s, where, workers, bar)
        held = _judge(res.best, s, ("one-door-v0",), seeds, workers, sim=judge)["one-door-v0"]
        held["mann_whitney_p_vs_hand"] = _mw(held["fitness"], hand["fitness"])
        held["reaches_hand"] = bool(held["mean_fitness"] >= hand["fitness_ci"][0])
        rows[str(b)] = {"training": info, "held_out": _strip(held)}
        mappings[b] = res.best
    return {"train_motion": motion, "hand": _strip(hand), "budgets": rows}, mappings


def hard_study(budget: int, holdout_seeds: int, time_limit: float, motion: str, workers: int | None, where, bar):
    """Train from hand in the hard rooms; judge trained and hand there on held-out seeds."""
    judge = sim_config_to_dict(SimConfig())
    seeds = list(range(holdout_seeds))
    s = _settings("hand", budget // POPSIZE, HARD_ROOMS, 3, time_limit, motion)
    res, info = _train("hard", s, where, workers, bar)
    hand = _judge(default_mapping("primitive"), s, HARD_ROOMS, seeds, workers, sim=judge)
    trained = _judge(res.best, s, HARD_ROOMS, seeds, workers, sim=judge)
    from scipy.stats import fisher_exact

    rooms = {}
    for r in HARD_ROOMS:
        t, h = trained[r], hand[r]
        table = [[t["passes"], t["cycles"] - t["passes"]], [h["passes"], h["cycles"] - h["passes"]]]
        rooms[r] = {
            "trained": _strip(t),
            "hand": _strip(h),
            "fisher_p": float(fisher_exact(table).pvalue),
            "mann_whitney_p": _mw(t["fitness"], h["fitness"]),
        }
    return {"train_motion": motion, "budget": budget, "training": info, "rooms": rooms}


def twotimescale_study(offline: Any, runs: int, cycles: int, workers: int | None) -> dict[str, Any]:
    """Online alone, offline alone, both, and hand, in held-out runs of ``cycles`` cycles of one-door-v0."""
    s = _settings("hand", 1, ("one-door-v0",), 5, 60.0, "dynamic")
    judge = sim_config_to_dict(SimConfig(protocol=Protocol(cycles=cycles)))
    seeds = list(range(runs))
    hand = default_mapping("primitive")
    plan = {
        "online alone (naive, learning)": (None, True),
        "offline alone (optimised, no learning)": (offline, False),
        "both (optimised, learning)": (offline, True),
        "hand, no learning": (hand, False),
        "hand, learning": (hand, True),
    }
    rows: dict[str, Any] = {}
    room = ("one-door-v0",)
    with make_executor("process", workers) as ex:  # one pool for every row (not one per naive run)
        for name, (mapping, learn) in plan.items():
            if mapping is None:  # a naive mapping per run, drawn from the run's seed, as benchmarks/learning.py does
                per = [evaluate_mapping(naive_mapping(k), s, room, [k], ex, learn=True, sim=judge) for k in seeds]
                rows[name] = _merge([p["one-door-v0"] for p in per])
            else:
                rows[name] = evaluate_mapping(mapping, s, room, seeds, ex, learn=learn, sim=judge)["one-door-v0"]
    ref = rows["both (optimised, learning)"]["fitness"]
    for b in rows.values():
        b["mann_whitney_p_vs_both"] = _mw(b["fitness"], ref)
    return {"runs": runs, "cycles": cycles, "rows": {n: _strip(b) for n, b in rows.items()}}


def _merge(parts: list[dict[str, Any]]) -> dict[str, Any]:
    """One runs-of-cycles summary from single-run summaries (``evaluate_mapping``'s keys)."""
    from scipy.stats import t

    from immunav.framework.batch.summary import wilson_interval

    fit = [f for p in parts for f in p["fitness"]]
    cycles, passes = sum(p["cycles"] for p in parts), sum(p["passes"] for p in parts)
    times = [p["mean_pass_time_s"] * p["passes"] for p in parts if p["passes"]]
    m = statistics.fmean(fit)
    half = float(t.ppf(0.975, len(fit) - 1)) * statistics.stdev(fit) / len(fit) ** 0.5 if len(fit) > 1 else 0.0
    return {
        "runs": len(fit),
        "cycles": cycles,
        "passes": passes,
        "pass_rate": passes / cycles if cycles else 0.0,
        "pass_rate_ci": list(wilson_interval(passes, cycles)),
        "mean_pass_time_s": sum(times) / passes if passes else None,
        "collisions_per_run": statistics.fmean(p["collisions_per_run"] for p in parts),
        "mean_fitness": m,
        "fitness_ci": [max(0.0, m - half), m + half],
        "fitness": fit,
    }


def run(
    studies: tuple[str, ...] = STUDIES,
    budgets: tuple[int, ...] = (64, 128, 256),
    holdout_seeds: int = 100,
    hard_seeds: int = 50,
    hard_time_limit: float = 120.0,
    runs: int = 20,
    cycles: int = 10,
    motion: str = "kinematic",
    workers: int | None = None,
    state_dir: str | Path | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    t_start = time.perf_counter()
    out: dict[str, Any] = {"studies": list(studies)}
    gens = sum(b // POPSIZE for b in budgets) * ("budget" in studies or "twotimescale" in studies)
    gens += budgets[len(budgets) // 2] // POPSIZE * ("hard" in studies)
    bar = progress_bar(gens, "offline budget", enabled=progress, unit="gen")
    with tempfile.TemporaryDirectory() as tmp:
        where = Path(state_dir or tmp)
        where.mkdir(parents=True, exist_ok=True)
        mappings: dict[int, Any] = {}
        if "budget" in studies or "twotimescale" in studies:
            out["budget"], mappings = budget_study(list(budgets), holdout_seeds, motion, workers, where, bar)
        if "hard" in studies:
            mid = budgets[len(budgets) // 2]
            out["hard"] = hard_study(mid, hard_seeds, hard_time_limit, motion, workers, where, bar)
        if "twotimescale" in studies:
            out["twotimescale"] = twotimescale_study(mappings[max(budgets)], runs, cycles, workers)
    bar.close()
    out["experiment_wall_s"] = round(time.perf_counter() - t_start, 1)
    return out


def format_result(res: dict[str, Any]) -> str:
    head = ["mapping", "passed (95 % CI)", "time per pass", "collisions/run", "mean L_f (95 % CI)", "p"]
    lines = []
    if "budget" in res:
        b = res["budget"]
        body = [["hand-designed", *judged_cells(b["hand"]), ""]]
        for k, row in b["budgets"].items():
            t = row["training"]
            name = f"naive, {k} candidates ({t['wall_s'] / 60:.1f} min)"
            body.append([name, *judged_cells(row["held_out"]), f"{row['held_out']['mann_whitney_p_vs_hand']:.3g}"])
        lines += [
            f"budget: CMA-ES from naive, trained {b['train_motion']}; held out one-door-v0, wheel dynamics, "
            "single passes (p: Mann-Whitney of L_f vs hand)",
            markdown_table(head, body),
        ]
        for k, row in b["budgets"].items():
            lines.append(
                f"  {k}: reaches hand within its interval: {'yes' if row['held_out']['reaches_hand'] else 'no'}"
            )
    if "hard" in res:
        h = res["hard"]
        body = []
        for r, x in h["rooms"].items():
            body.append([f"{r} hand", *judged_cells(x["hand"]), ""])
            body.append([f"{r} trained", *judged_cells(x["trained"]), f"{x['fisher_p']:.3g}"])
        lines += [
            f"\nhard rooms: CMA-ES from hand, {h['budget']} candidates, trained {h['train_motion']} in "
            f"{', '.join(h['rooms'])} ({h['training']['wall_s'] / 60:.1f} min); held out at wheel dynamics "
            "(p: Fisher's exact test on passes)",
            markdown_table(head, body),
        ]
    if "twotimescale" in res:
        w = res["twotimescale"]
        body = [[n, *judged_cells(b), f"{b['mann_whitney_p_vs_both']:.3g}"] for n, b in w["rows"].items()]
        lines += [
            f"\ntwo timescales: one-door-v0, {w['runs']} held-out runs of {w['cycles']} cycles, wheel dynamics "
            "(p: Mann-Whitney of run L_f vs both)",
            markdown_table(head, body),
        ]
    lines.append(f"experiment wall time: {res['experiment_wall_s'] / 60:.1f} min")
    return "\n".join(lines)


def _main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--study", default="all", help=f"all or one of {', '.join(STUDIES)}")
    ap.add_argument("--budgets", default="64,128,256", help="candidate evaluations, multiples of 8")
    ap.add_argument("--holdout-seeds", type=int, default=100)
    ap.add_argument("--hard-seeds", type=int, default=50)
    ap.add_argument("--hard-time-limit", type=float, default=120.0)
    ap.add_argument("--runs", type=int, default=20, help="two-timescale runs")
    ap.add_argument("--cycles", type=int, default=10, help="cycles per two-timescale run")
    ap.add_argument("--train-motion", default="kinematic", choices=("kinematic", "dynamic"))
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--state-dir", type=Path, default=None, help="keep the training states here (resumable)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--export", nargs=2, metavar=("STATE", "FILE"), help="write a finished state's mapping; no run")
    a = ap.parse_args(argv)
    if a.export:
        try:
            m = export_mapping(*a.export)
        except ImmunavError as exc:
            ap.exit(2, f"offline_budget.py: {exc}\n")
        print(f"{a.export[1]}: {m.description}")
        return
    studies = STUDIES if a.study == "all" else (a.study,)
    if any(s not in STUDIES for s in studies):
        ap.error(f"--study must be all or one of {', '.join(STUDIES)}, got {a.study!r}")
    try:
        budgets = tuple(int(x) for x in a.budgets.split(","))
    except ValueError:
        ap.error(f"--budgets takes comma-separated integers, got {a.budgets!r}")
    if any(b < 2 * POPSIZE or b % POPSIZE or b > 4096 for b in budgets):
        ap.error(f"each budget must be a multiple of {POPSIZE} between {2 * POPSIZE} and 4096, got {a.budgets!r}")
    if not (2 <= a.holdout_seeds <= 1000 and 2 <= a.hard_seeds <= 1000 and 2 <= a.runs <= 1000):
        ap.error("--holdout-seeds, --hard-seeds and --runs must be between 2 and 1000")
    if not 1 <= a.cycles <= 100 or not 1.0 <= a.hard_time_limit <= 1000.0:
        ap.error("--cycles must be 1..100 and --hard-time-limit 1..1000 s")
    res = run(
        studies,
        budgets,
        a.holdout_seeds,
        a.hard_seeds,
        a.hard_time_limit,
        a.runs,
        a.cycles,
        a.train_motion,
        a.workers,
        a.state_dir,
        progress=not a.json and sys.stderr.isatty(),
    )
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
