"""``immunav bench``: every arbiter × scenario × seed, in parallel, into a crash-safe SQLite file, summarised.

A row is one run of the paper's protocol (``--cycles K`` / ``--budget-s T``; by default a single pass).

    immunav bench --arbiters idiotypic,random,subsumption --scenarios one-door-v0 --seeds 100 --db results.sqlite
    immunav bench --arbiters idiotypic:learn=true,random-stimulated --cycles 10 --seeds 30 --db runs.sqlite
    immunav bench --summary-only --db results.sqlite [--csv summary.csv] [--plots figs/]
    immunav bench --replay ROW --db results.sqlite

Killed at any moment and started again with the same command, a batch runs only the runs that are missing.
See docs/batch.md.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import signal
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..plugins.config import ConfigError
from ..plugins.registry import scenarios
from ..validation import MAX_SEED, check_writable
from . import Command, UsageError
from .failures import Stopped
from .options import (
    MAX_SIM_S,
    add_world_arguments,
    file_path,
    float_option,
    int_option,
    seed_number,
    sim_config_from_args,
    split_specs,
)
from .team_options import add_team_arguments, team_specs

__all__ = ["COMMAND"]

log = logging.getLogger(__name__)


MAX_SEEDS = 100_000  # seeds per combination
MAX_RUNS = 1_000_000  # runs planned in one batch (arbiters x scenarios x seeds)
MAX_WORKERS = 256  # --workers; local processes are also held to 4 per core
WORKERS_PER_CORE = 4


def _configure(ap: argparse.ArgumentParser) -> None:
    what = ap.add_argument_group("what to run")
    what.add_argument(
        "--arbiters",
        nargs="+",
        default=None,
        metavar="SPEC",
        help="arbiter specs id[:key=value,...], comma- or space-separated (default: idiotypic,random; none "
        "with --team)",
    )
    what.add_argument(
        "--scenarios",
        nargs="+",
        default=["one-door-v0"],
        metavar="SPEC",
        help="scenario specs id[:key=value,...] or scenario files (.yaml), or 'all' (default: one-door-v0)",
    )
    what.add_argument(
        "--seeds",
        type=int_option(1, MAX_SEEDS),
        default=10,
        metavar="N",
        help=f"seeds (runs) per combination, 1 .. {MAX_SEEDS:,} (default: 10)",
    )
    what.add_argument(
        "--seed-start", type=seed_number, default=0, metavar="S", help="first seed, 0 .. 2^63 - 1 (default: 0)"
    )
    add_world_arguments(what)
    add_team_arguments(what, bench=True)
    how = ap.add_argument_group("how")
    how.add_argument("--db", type=file_path, default=Path("results.sqlite"), help="results file (default: %(default)s)")
    how.add_argument(
        "--workers",
        type=int_option(1, MAX_WORKERS),
        default=None,
        metavar="N",
        help=f"parallel workers, 1 .. {MAX_WORKERS}, local ones at most {WORKERS_PER_CORE} per core "
        "(default: one per core)",
    )
    how.add_argument(
        "--episode-timeout",
        type=float_option(0.0, MAX_SIM_S, strict=True),
        default=None,
        metavar="S",
        help="seconds of CPU time a run may use before it is stopped and recorded as FAILED (default: 10 times "
        "what its simulated time should take, at least 60 s; a run not computing is stopped after 10 times S of "
        "wall clock; see docs/batch.md)",
    )
    how.add_argument(
        "--backend",
        choices=["process", "ray"],
        default="process",
        help="local worker processes, or Ray tasks (pip install 'immunav[ray]')",
    )
    how.add_argument(
        "--ray-address",
        default=None,
        metavar="ADDR",
        help="an existing Ray cluster ('auto', 'ray://host:10001'); default: start a local Ray",
    )
    how.add_argument(
        "--start-method",
        choices=["spawn", "forkserver"],
        default="spawn",
        help="how worker processes start (never fork: PyBullet) (default: %(default)s)",
    )
    how.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (there is none when not on a terminal, or with --json)",
    )
    out = ap.add_argument_group("results")
    out.add_argument("--summary-only", action="store_true", help="summarise --db without running anything")
    out.add_argument(
        "--replay",
        type=int_option(1, MAX_SEED),
        default=None,
        metavar="ROW",
        help="run row ROW of --db again and compare its metrics with the stored ones",
    )
    out.add_argument(
        "--csv",
        type=file_path,
        default=None,
        metavar="FILE",
        help="write the summary to FILE and the pairwise tests to FILE's stem + _pairwise.csv",
    )
    out.add_argument(
        "--plots",
        type=Path,
        default=None,
        metavar="DIR",
        help="write times/success/collisions figures (PNG and SVG) to DIR",
    )
    out.add_argument("--json", action="store_true", help="print one JSON object instead of tables")


def _bench(a: argparse.Namespace) -> int:
    _check_outputs(a)
    if a.replay is not None:
        return _replay(a)
    if a.summary_only:
        return _summary_only(a)
    return _run(a)


def _check_outputs(a: argparse.Namespace) -> None:
    """--db (when runs will be stored), --csv and its pairwise file, and --plots can be written, before any run."""
    if a.replay is None and not a.summary_only:
        check_writable(a.db, "--db file")
    if a.csv is not None:
        check_writable(a.csv, "--csv file")
        check_writable(a.csv.with_name(a.csv.stem + "_pairwise.csv"), "--csv pairwise file")
    if a.plots is not None:
        check_writable(a.plots, "--plots folder", folder=True)


def _check_backend(a: argparse.Namespace) -> None:
    from ..batch.executor import default_workers

    if a.backend == "process" and a.workers is not None and a.workers > WORKERS_PER_CORE * default_workers():
        raise UsageError(
            f"--workers {a.workers} is more than {WORKERS_PER_CORE} per core ({default_workers()} core(s) here: at most "
            f"{WORKERS_PER_CORE * default_workers()}); more would only slow the batch down"
        )
    if a.backend == "ray" and importlib.util.find_spec("ray") is None:
        raise UsageError("--backend ray needs Ray: pip install 'immunav[ray]'")
    if a.ray_address and a.backend != "ray":
        raise UsageError("--ray-address needs --backend ray")


def _plan(a: argparse.Namespace) -> list[Any]:
    """Every run of the batch; every name and option checked before the file is touched."""
    from ..batch import plan_jobs

    if a.seed_start + a.seeds - 1 > MAX_SEED:
        raise UsageError(f"--seed-start {a.seed_start} with --seeds {a.seeds} goes beyond the largest seed, {MAX_SEED}")
    _check_backend(a)
    scen_specs = split_specs(a.scenarios)
    if scen_specs == ["all"]:
        scen_specs = scenarios().ids()
    arb_specs = split_specs(a.arbiters if a.arbiters is not None else ([] if a.team else ["idiotypic", "random"]))
    planned = (len(arb_specs) + len(a.team)) * len(scen_specs) * a.seeds
    if planned > MAX_RUNS:
        raise UsageError(
            f"{len(arb_specs) + len(a.team)} arbiter(s) and team(s) x {len(scen_specs)} scenario(s) x {a.seeds} "
            f"seeds is {planned:,} runs; one batch holds at most {MAX_RUNS:,} (split it: the same --db collects them)"
        )
    seeds = list(range(a.seed_start, a.seed_start + a.seeds))
    teams = [team_specs(t) for t in a.team]
    return plan_jobs(arb_specs, scen_specs, seeds, sim_config_from_args(a), robots=a.robots, teams=teams)


def _run(a: argparse.Namespace) -> int:
    from ..batch import ResultStore

    jobs = _plan(a)
    executor = None
    if a.backend == "ray":  # reach the cluster (or refuse) before the database is created
        from ..batch import make_executor

        executor = make_executor(a.backend, a.workers, ray_address=a.ray_address, start_method=a.start_method)
    with ResultStore(a.db) as store:
        todo = len(store.missing(jobs))
        print(f"bench: {len(jobs)} runs planned, {len(jobs) - todo} already in {a.db}, {todo} to run", file=sys.stderr)
        report = _run_missing(a, jobs, store, todo, executor) if todo else None
        if executor is not None and not todo:
            executor.close()
        planned_keys = {(j.config_key, j.seed) for j in jobs}  # not other seeds the file may hold for these configs
        rows = [r for r in store.rows({k for k, _ in planned_keys}) if (r.job.config_key, r.seed) in planned_keys]
        failures = [f for f in store.failures() if (f.job.config_key, f.seed) in planned_keys]
    _report(
        a,
        rows,
        failures,
        extra={
            "planned": len(jobs),
            "already_stored": len(jobs) - todo,
            "ran": report.ran if report else 0,
            "stored": report.stored if report else 0,
            "failed": len(report.failed) if report else 0,
        },
    )
    return 1 if failures else 0


def _run_missing(a: argparse.Namespace, jobs: list[Any], store: Any, todo: int, executor: Any = None) -> Any:
    """Run the jobs the store lacks (on ``executor``, else one made here); a full disk or a signal says what was
    kept."""
    from ..batch import StoreError, make_executor, run_batch

    if executor is None:
        executor = make_executor(a.backend, a.workers, ray_address=a.ray_address, start_method=a.start_method)
    before = store.count()
    kept = "run(s) of this batch were stored and are kept, {} were not: run the same command again to resume"
    try:
        with executor:
            print(f"bench: {executor.workers} {a.backend} worker(s)", file=sys.stderr)
            progress = not (a.no_progress or a.json)
            report = run_batch(jobs, store, executor, progress=progress, episode_timeout=a.episode_timeout)
    except StoreError as exc:
        stored = store.count() - before
        raise UsageError(f"{exc}; {stored} " + kept.format(todo - stored)) from None
    except (Stopped, KeyboardInterrupt) as exc:
        stored = store.count() - before
        signum = exc.signum if isinstance(exc, Stopped) else signal.SIGINT
        raise Stopped(signum, f"{stored} " + kept.format(todo - stored)) from None
    for job, err in report.failed:
        print(f"bench: FAILED {' '.join(job.label[:2])} seed {job.seed}: {err}", file=sys.stderr)
    return report


def _summary_only(a: argparse.Namespace) -> int:
    from ..batch import ResultStore

    with ResultStore(a.db, readonly=True) as store:
        rows = store.rows()
        failures = store.failures()
    if not rows and not failures:
        raise UsageError(f"results database {str(a.db)!r} holds no runs")
    _report(a, rows, failures)
    return 0


def _report(a: argparse.Namespace, rows: list[Any], failures: list[Any], extra: dict[str, Any] | None = None) -> None:
    from ..batch import format_pairs, format_table, pairwise, summarise, write_csv

    groups = summarise(rows)
    tests = pairwise(rows)
    written: list[str] = []
    if a.csv:  # each file is written whole or not at all (validation.atomic_write): an error is exit 2
        pairs_path = a.csv.with_name(a.csv.stem + "_pairwise.csv")
        write_csv(a.csv, groups)
        write_csv(pairs_path, tests)
        written += [str(a.csv), str(pairs_path)]
    if a.plots:
        from ..batch.plots import write_plots

        written += [str(p) for p in write_plots(rows, groups, a.plots)]
    if a.json:
        print(
            json.dumps(
                {
                    **({"batch": extra} if extra else {}),
                    "summary": [asdict(g) for g in groups],
                    "pairwise": [asdict(t) for t in tests],
                    "failed": [f.as_dict() for f in failures],
                    "files": written,
                }
            )
        )
        return
    if groups:
        print(format_table(groups))
    if tests:
        print("\nMann–Whitney U, two-sided (time: every run's simulated time, a failed cycle at the time limit):")
        print(format_pairs(tests))
    if failures:
        print(f"\n{len(failures)} run(s) FAILED and are not in the summary (the same command runs them again):")
        for f in failures:
            print(f"FAILED {f.arbiter} {f.scenario} seed {f.seed}: {f.error}")
    for w in written:
        print(f"wrote {w}", file=sys.stderr)


def _replay(a: argparse.Namespace) -> int:
    from ..batch import ResultStore, package_versions, replay

    with ResultStore(a.db, readonly=True) as store:
        row = store.row(a.replay)
    try:
        metrics = replay(row)
    except ConfigError as exc:
        raise UsageError(f"row {row.id} cannot be re-run with this immunav: {exc}") from None
    same = all(metrics.get(k) == v for k, v in row.metrics.items())  # what was stored is reproduced
    now = package_versions()
    drift = {k: (v, now.get(k)) for k, v in row.versions.items() if now.get(k) != v}
    if a.json:
        print(
            json.dumps(
                {
                    "row": row.id,
                    "seed": row.seed,
                    "arbiter": row.arbiter,
                    "scenario": row.scenario,
                    "settings": row.settings,
                    "stored": row.metrics,
                    "replayed": metrics,
                    "identical": same,
                    "version_differences": drift,
                    "git_commit": row.git_commit,
                }
            )
        )
    else:
        print(
            f"row {row.id}: {row.arbiter} in {row.scenario} ({row.settings}), seed {row.seed}, "
            f"recorded at commit {row.git_commit or '?'}"
        )
        print(f"  stored   {json.dumps(row.metrics, sort_keys=True)}")
        print(f"  replayed {json.dumps(metrics, sort_keys=True)}")
        print("  identical" if same else "  DIFFERENT")
        for k, (then, now_v) in drift.items():
            print(f"  note: {k} was {then}, is {now_v}")
    return 0 if same else 1


COMMAND = Command("bench", "run arbiters x scenarios x seeds into a SQLite file and summarise them", _configure, _bench)
