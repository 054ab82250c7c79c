"""``immunav train --method cma``: optimise the idiotypic network's mapping offline with CMA-ES
(``docs/training.md``).

    immunav train [--method cma] --out trained.json [--optimise paratope|idiotope|both] [--init hand|naive|random|FILE]
                  [--popsize 10] [--generations 10 | --budget N] [--scenarios one-door-v0,...] [--seeds 10]
                  [--cycles K] [--train-time-limit S] [--holdout-seeds 20] [--holdout-scenarios ...]
                  [--backend process|ray] [--resume] [--report DIR] [--json]

A training method of the idiotypic plugin (:data:`METHOD`), declared under the ``immunav.train_methods`` entry
points in the distribution's ``pyproject.toml``: the framework's ``train`` command finds it there and knows
nothing else of it. ``--budget`` counts candidate evaluations (each runs the generation's training seeds).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shlex
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from immunav.framework.batch import parse_spec, sim_config_to_dict
from immunav.framework.batch.summary import markdown_table
from immunav.framework.cli import UsageError
from immunav.framework.cli.options import (
    add_world_arguments,
    bounded,
    positive_int,
    seed_number,
    sim_config_from_args,
    split_specs,
)
from immunav.framework.cli.train import TrainMethod, check_out, state_path
from immunav.framework.plugins.config import parse_options
from immunav.framework.plugins.registry import scenarios
from immunav.framework.validation import (
    MAX_BOUND,
    MAX_POPSIZE,
    MAX_SEED,
    MAX_SIM_S,
    InputError,
    atomic_write,
    describe,
    finite_float,
)

from .training import (
    PARAMETER_SETS,
    TrainError,
    TrainSettings,
    check_settings_against,
    completed_generations,
    evaluate_mapping,
    judged_cells,
    train,
)

__all__ = ["METHOD"]


DEFAULT_HOLDOUT = "two-door-v0,two-room-v0,one-door-anywhere-v0"
DEFAULT_CYCLES = 3


def _configure(ap: Any) -> None:
    """CMA-ES's own flags, in its argument group of ``immunav train --help``."""
    what = search = data = how = ap
    what.add_argument(
        "--optimise",
        choices=PARAMETER_SETS,
        default="paratope",
        help="which affinities CMA-ES changes (default: %(default)s)",
    )
    what.add_argument(
        "--init",
        default="hand",
        metavar="hand|naive|random|FILE",
        help="the starting mean: the hand-designed mapping, small random affinities, uniform within "
        "the bounds, or a mapping file (default: %(default)s)",
    )
    what.add_argument(
        "--init-seed",
        type=seed_number,
        default=0,
        metavar="S",
        help="seed of a naive or random start (default: 0)",
    )
    what.add_argument(
        "--bounds",
        default="-10,10",
        metavar="LO,HI",
        help=f"affinity bounds, within +-{MAX_BOUND:g}; write --bounds=-5,5 when LO is negative (default: %(default)s)",
    )
    what.add_argument(
        "--arbiter-opt",
        action="append",
        metavar="KEY=VALUE",
        default=[],
        help="an idiotypic option for every candidate, e.g. idiotope=false (repeatable)",
    )
    search.add_argument(
        "--popsize",
        type=bounded(int, 2, maximum=MAX_POPSIZE),
        default=10,
        help=f"candidates per generation, 2..{MAX_POPSIZE} (default: %(default)s)",
    )
    search.add_argument("--generations", type=positive_int, default=None, metavar="G", help="(default: 10)")
    search.add_argument(
        "--sigma",
        type=bounded(float, 1e-9, maximum=MAX_BOUND),
        default=1.0,
        help="CMA-ES's first step size (default: %(default)s)",
    )
    data.add_argument(
        "--scenarios",
        default="one-door-v0",
        metavar="SPEC,...",
        help="training scenarios, id[:key=value] separated by commas (default: %(default)s)",
    )
    data.add_argument("--seeds", type=positive_int, default=10, metavar="N", help="training seeds (default: 10)")
    data.add_argument(
        "--seed-start",
        type=seed_number,
        default=1000,
        metavar="S",
        help="first training seed (default: %(default)s; held-out seeds are 0..N-1, disjoint)",
    )
    data.add_argument(
        "--batch",
        type=positive_int,
        default=None,
        metavar="N",
        help="seeds per generation, drawn afresh from the training seeds (default: all of them)",
    )
    data.add_argument(
        "--select",
        type=positive_int,
        default=None,
        metavar="N",
        help="score the final choice on the first N training seeds (default: all)",
    )
    data.add_argument(
        "--train-time-limit",
        type=bounded(float, 1e-9, maximum=MAX_SIM_S),
        default=None,
        metavar="S",
        help="a cycle's time limit while training (default: the scenario's, 1000 s; failed cycles dominate the cost)",
    )
    data.add_argument(
        "--holdout-scenarios",
        default=DEFAULT_HOLDOUT,
        metavar="SPEC,...",
        help="unseen scenarios to judge on as well as the training ones (default: %(default)s)",
    )
    add_world_arguments(data)
    how.add_argument(
        "--backend",
        choices=["process", "ray"],
        default="process",
        help="local worker processes or Ray tasks (default: %(default)s)",
    )
    how.add_argument("--workers", type=positive_int, default=None, help="parallel workers (default: one per core)")
    how.add_argument("--ray-address", default=None, metavar="ADDR", help="an existing Ray cluster (with --backend ray)")
    how.add_argument(
        "--report",
        type=Path,
        default=None,
        metavar="DIR",
        help="write the learning curve and the held-out table (PNG and CSV) here",
    )


def _specs(text: str) -> tuple[str, ...]:
    """Scenario specs (``id[:key=value,...]``, comma-separated as in ``bench``), each checked now."""
    out = tuple(split_specs([text]))
    for spec in out:  # an unknown scenario or option is an error before anything runs
        scenarios().create(*parse_spec(spec))
    return out


def settings_from_args(a: argparse.Namespace) -> TrainSettings:
    if a.budget is not None and a.generations is not None:
        raise UsageError("give --budget or --generations, not both")
    generations = a.generations or (math.ceil(a.budget / a.popsize) if a.budget else 10)
    try:
        lo, hi = (finite_float(v, "--bounds", minimum=-MAX_BOUND, maximum=MAX_BOUND) for v in a.bounds.split(","))
    except (ValueError, InputError):
        raise UsageError(
            f"--bounds must be LO,HI (two numbers within +-{MAX_BOUND:g}), got {describe(a.bounds)}"
        ) from None
    if a.cycles is None and a.budget_s is None:  # a run of several cycles: L_f over a run, not of one episode
        a.cycles = DEFAULT_CYCLES
    cfg = sim_config_from_args(a)
    a.judge_sim = sim_config_to_dict(cfg)  # held-out runs: the protocol as given, at the full time limit
    if a.train_time_limit is not None:
        try:
            cfg = replace(cfg, protocol=replace(cfg.protocol, time_limit=a.train_time_limit))
        except ValueError as exc:
            raise UsageError(f"--train-time-limit: {exc}") from None
    check_out(a.out, a.resume)
    if a.seed_start + a.seeds - 1 > MAX_SEED:
        raise UsageError(f"--seed-start {a.seed_start} with --seeds {a.seeds} goes beyond the largest seed, {MAX_SEED}")
    seeds = range(a.seed_start, a.seed_start + a.seeds)
    if a.holdout_seeds and a.seed_start < a.holdout_seeds:
        raise UsageError(
            f"held-out seeds 0..{a.holdout_seeds - 1} overlap the training seeds {seeds.start}.."
            f"{seeds.stop - 1}: give --seed-start >= {a.holdout_seeds} (or fewer --holdout-seeds)"
        )
    try:
        s = TrainSettings(
            optimise=a.optimise,
            init=a.init,
            init_seed=a.init_seed,
            lower=lo,
            upper=hi,
            sigma0=a.sigma,
            popsize=a.popsize,
            generations=generations,
            seed=a.seed,
            scenarios=_specs(a.scenarios),
            seeds=tuple(seeds),
            batch=a.batch,
            select=a.select,
            arbiter_options=parse_options(a.arbiter_opt),
            sim=sim_config_to_dict(cfg),
        )
        check_settings_against(s)
    except TrainError as exc:
        raise UsageError(str(exc)) from None
    return s


def _train(a: argparse.Namespace, options: dict[str, str] | None = None) -> int:
    from immunav.framework.batch import make_executor

    if options:
        raise UsageError(
            f"--method cma takes no --method-opt (got {', '.join(sorted(options))}): its options are flags, "
            "see immunav train --help"
        )
    s = settings_from_args(a)
    holdout = [h for h in _specs(a.holdout_scenarios) if h not in s.scenarios]
    state = state_path(a.out)
    shown, bar = _progress(a, s, state)
    try:
        with make_executor(a.backend, a.workers, ray_address=a.ray_address) as ex:  # before any file is written
            res = train(s, state, resume=a.resume, executor=ex, on_generation=shown)
    finally:
        if bar is not None:
            bar.close()
    judged = _holdout(a, s, res, holdout) if a.holdout_seeds else {}  # the state is kept until it is written
    _save_mapping(a, s, res, state, judged)
    report: dict[str, Any] = {
        "method": "cma",
        "out": str(a.out),
        "best_fitness": res.best_fitness,
        "start_fitness": res.start_fitness,
        "generations": len(res.history),
        "evaluations": res.evaluations,
        "history": res.history,
        "holdout": judged,
    }
    if a.report:
        _write_report(a.report, report)
    print(json.dumps(report) if a.json else _format(report, s))
    return 0


def _progress(a: argparse.Namespace, s: TrainSettings, state: Path) -> tuple[Callable[[dict[str, Any]], None], Any]:
    """What each finished generation shows (a bar on a terminal, never with --json; else a line), and the bar."""
    bar = None
    if not (a.no_progress or a.json) and sys.stderr.isatty():
        from tqdm import tqdm

        done = completed_generations(state) if a.resume else 0
        bar = tqdm(total=s.generations, initial=done, unit="gen", desc="train", dynamic_ncols=True)

    def shown(row: dict[str, Any]) -> None:
        if bar is not None:
            bar.update(1)
            bar.set_postfix(evals=row["evaluations"], best=f"{row['best']:.4g}", mean=f"{row['mean']:.4g}")
        else:
            print(
                f"train: generation {row['generation'] + 1}/{s.generations}, {row['evaluations']} candidates, "
                f"best {row['best']:.4g}, mean {row['mean']:.4g}",
                file=sys.stderr,
                flush=True,
            )

    return shown, bar


def _save_mapping(a: argparse.Namespace, s: TrainSettings, res: Any, state: Path, judged: dict[str, Any]) -> None:
    """Write the best mapping with its provenance (and the held-out judgement) to --out, then remove the
    finished training's state."""
    from immunav.framework import __version__
    from immunav.framework.batch import git_commit

    kept = res.best_fitness <= res.start_fitness
    res.best.description = (
        f"Optimised by immunav train (CMA-ES, {s.optimise}) from {s.init}: run L_f {res.best_fitness:.4g} on the "
        f"training set against {res.start_fitness:.4g} at the start"
        + (" (nothing better was found: this is the starting mapping)." if kept else ".")
    )
    res.best.provenance = {
        "command": "immunav " + shlex.join(getattr(a, "argv", ["train"])),
        "method": "cma",
        "settings": s.to_dict(),
        "generations": len(res.history),
        "evaluations": res.evaluations,
        "best_fitness": res.best_fitness,
        "start_fitness": res.start_fitness,
        "history": [{k: r[k] for k in ("generation", "best", "mean", "sigma")} for r in res.history],
        "holdout": {"seeds": f"0-{a.holdout_seeds - 1}", "scenarios": judged} if judged else {},
        "immunav": __version__,
        "git_commit": git_commit(),
    }
    try:
        res.best.save(a.out)
    except OSError as exc:
        raise UsageError(
            f"cannot write {str(a.out)!r}: {exc.strerror}; the training is kept in {state}, "
            f"add --resume once the path is writable"
        ) from None
    state.unlink()  # the mapping holds the result and its history; a rerun starts afresh


def _holdout(a: argparse.Namespace, s: TrainSettings, res: Any, holdout: list[str]) -> dict[str, Any]:
    """The start and the optimised mapping judged on the held-out seeds, per scenario, with a Mann–Whitney p."""
    from scipy.stats import mannwhitneyu

    from immunav.framework.batch import make_executor

    seeds = list(range(a.holdout_seeds))
    scen = list(dict.fromkeys([*s.scenarios, *holdout]))
    with make_executor(a.backend, a.workers, ray_address=a.ray_address) as ex:  # reached once before: no error
        judged = {
            name: evaluate_mapping(m, s, scen, seeds, ex, sim=a.judge_sim)
            for name, m in (("start", res.start), ("optimised", res.best))
        }
    out = {}
    for sc in scen:
        x, y = judged["optimised"][sc]["fitness"], judged["start"][sc]["fitness"]
        p = 1.0 if x == y else float(mannwhitneyu(x, y, alternative="two-sided").pvalue)
        out[sc] = {name: {k: v for k, v in judged[name][sc].items() if k != "fitness"} for name in judged} | {
            "mann_whitney_p": p
        }
    return out


def _format(rep: dict[str, Any], s: TrainSettings) -> str:
    gens = rep["generations"]
    lines = [
        f"wrote {rep['out']}: {s.optimise} from {s.init}, {gens} generation{'s' * (gens != 1)} of {s.popsize} "
        f"candidates; run L_f on the training set {rep['start_fitness']:.4g} -> {rep['best_fitness']:.4g}"
        + (" (the start was kept: nothing better was found)" if rep["best_fitness"] <= rep["start_fitness"] else "")
    ]
    if rep["holdout"]:
        head = [
            "held out",
            "mapping",
            "cycles passed (95 % CI)",
            "time per pass",
            "collisions/run",
            "mean run L_f (95 % CI)",
            "Mann–Whitney p",
        ]
        body = []
        for sc, by in rep["holdout"].items():
            for name in ("start", "optimised"):
                body.append(
                    [
                        sc if name == "start" else "",
                        name,
                        *judged_cells(by[name]),
                        f"{by['mann_whitney_p']:.3g}" if name == "optimised" else "",
                    ]
                )
        lines.append(markdown_table(head, body))
    return "\n".join(lines)


_HOLDOUT_COLUMNS = [
    "scenario",
    "mapping",
    "runs",
    "cycles",
    "passes",
    "pass_rate",
    "pass_rate_low",
    "pass_rate_high",
    "mean_pass_time_s",
    "collisions_per_run",
    "mean_fitness",
    "fitness_low",
    "fitness_high",
    "mann_whitney_p",
]


def _write_report(out: Path, rep: dict[str, Any]) -> None:
    """The learning curve (CSV and figure) and, with held-out runs, their table and figure, in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    try:
        out.mkdir(parents=True, exist_ok=True)
        with atomic_write(out / "learning_curve.csv", "w", what="CSV file", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["generation", "evaluations", "best", "mean", "best_so_far", "sigma"])
            for r in rep["history"]:
                w.writerow([r["generation"], r["evaluations"], r["best"], r["mean"], r["best_so_far"], r["sigma"]])
        _learning_figure(out / "learning_curve.png", rep)
        if rep["holdout"]:
            with atomic_write(out / "holdout.csv", "w", what="CSV file", newline="") as fh:
                w = csv.writer(fh)
                w.writerow(_HOLDOUT_COLUMNS)
                for sc, by in rep["holdout"].items():
                    for name in ("start", "optimised"):
                        b, p = by[name], by["mann_whitney_p"] if name == "optimised" else ""
                        counts = [b["runs"], b["cycles"], b["passes"], b["pass_rate"], *b["pass_rate_ci"]]
                        figures = [b["mean_pass_time_s"], b["collisions_per_run"], b["mean_fitness"]]
                        w.writerow([sc, name, *counts, *figures, *b["fitness_ci"], p])
            _holdout_figure(out / "holdout.png", rep["holdout"])
    except OSError as exc:
        raise UsageError(f"cannot write the report in {str(out)!r}: {exc.strerror}") from None


def _learning_figure(path: Path, rep: dict[str, Any]) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    gens = [r["generation"] + 1 for r in rep["history"]]
    ax.plot(gens, [r["best"] for r in rep["history"]], marker="o", ms=3, label="best of the generation")
    ax.plot(gens, [r["mean"] for r in rep["history"]], marker="o", ms=3, label="mean of the generation")
    ax.axhline(rep["start_fitness"], color="grey", ls="--", label="starting mapping (training set)")
    ax.set_xlabel("generation")
    ax.set_ylabel("run L_f (training seeds)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def _holdout_figure(path: Path, holdout: dict[str, Any]) -> None:
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(5, 1.6 * len(holdout)), 3.6))
    scen = list(holdout)
    for k, name in enumerate(("start", "optimised")):
        ms = [holdout[sc][name]["mean_fitness"] for sc in scen]
        err = [
            [m - holdout[sc][name]["fitness_ci"][0] for m, sc in zip(ms, scen)],
            [holdout[sc][name]["fitness_ci"][1] - m for m, sc in zip(ms, scen)],
        ]
        ax.bar([i + 0.38 * k for i in range(len(scen))], ms, 0.36, yerr=err, capsize=3, label=name)
    ax.set_xticks([i + 0.19 for i in range(len(scen))], scen, fontsize=8, rotation=15)
    ax.set_ylabel("mean run L_f, 95 % interval")
    ax.set_title("held-out seeds", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


METHOD = TrainMethod(
    "cma",
    "CMA-ES of the idiotypic network's mapping, judged on held-out runs",
    budget_unit="candidate evaluations (each runs the generation's training seeds; or --generations)",
    output="an idiotypic mapping (JSON; immunav run --arbiter idiotypic --arbiter-opt mapping=FILE)",
    configure=_configure,
    handler=_train,
)


def __getattr__(name: str) -> Any:
    """``COMMAND``: deprecated, ``train`` is the framework's command now and this module a method of it."""
    if name == "COMMAND":
        import warnings

        from immunav.framework.cli.train import COMMAND as command

        warnings.warn("immunav.agents.idiotypic.train_cli.COMMAND is deprecated: the train command is "
                      "immunav.framework.cli.train.COMMAND; this module's METHOD is its --method cma",
                      DeprecationWarning, stacklevel=2)  # fmt: skip
        return command
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
