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
import sys
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..plugins.config import ConfigError
from ..plugins.registry import scenarios
from . import Command, UsageError
from .options import add_world_arguments, sim_config_from_args, split_specs
from .team_options import add_team_arguments, team_specs

__all__ = ["COMMAND"]

log = logging.getLogger(__name__)


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None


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
    what.add_argument("--seeds", type=_int, default=10, metavar="N", help="seeds (runs) per combination (default: 10)")
    what.add_argument("--seed-start", type=_int, default=0, metavar="S", help="first seed (default: 0)")
    add_world_arguments(what)
    add_team_arguments(what, bench=True)
    how = ap.add_argument_group("how")
    how.add_argument("--db", type=Path, default=Path("results.sqlite"), help="results file (default: %(default)s)")
    how.add_argument("--workers", type=_int, default=None, metavar="N", help="parallel workers (default: one per core)")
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
        type=_int,
        default=None,
        metavar="ROW",
        help="run row ROW of --db again and compare its metrics with the stored ones",
    )
    out.add_argument(
        "--csv",
        type=Path,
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
    from ..batch import StoreError

    try:
        if a.replay is not None:
            return _replay(a)
        if a.summary_only:
            return _summary_only(a)
        return _run(a)
    except StoreError as exc:
        raise UsageError(str(exc)) from None


def _run(a: argparse.Namespace) -> int:
    from ..batch import BackendError, ResultStore, StoreError, make_executor, plan_jobs, run_batch

    if a.seeds < 1:
        raise UsageError(f"--seeds must be >= 1, got {a.seeds}")
    if a.seed_start < 0:
        raise UsageError(f"--seed-start must be >= 0, got {a.seed_start}")
    if a.workers is not None and a.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {a.workers}")
    if a.backend == "ray" and importlib.util.find_spec("ray") is None:
        raise UsageError("--backend ray needs Ray: pip install 'immunav[ray]'")
    if a.ray_address and a.backend != "ray":
        raise UsageError("--ray-address needs --backend ray")
    scen_specs = split_specs(a.scenarios)
    if scen_specs == ["all"]:
        scen_specs = scenarios().ids()
    arbiter_specs = split_specs(a.arbiters if a.arbiters is not None else ([] if a.team else ["idiotypic", "random"]))
    jobs = plan_jobs(
        arbiter_specs,
        scen_specs,
        list(range(a.seed_start, a.seed_start + a.seeds)),
        sim_config_from_args(a),
        robots=a.robots,
        teams=[team_specs(t) for t in a.team],
    )  # every name and option checked before the file is touched
    with ResultStore(a.db) as store:
        todo = len(store.missing(jobs))
        print(f"bench: {len(jobs)} runs planned, {len(jobs) - todo} already in {a.db}, {todo} to run", file=sys.stderr)
        report = None
        if todo:
            try:
                executor = make_executor(a.backend, a.workers, ray_address=a.ray_address, start_method=a.start_method)
            except BackendError as exc:
                raise UsageError(str(exc)) from None
            before = store.count()
            try:
                with executor:
                    print(f"bench: {executor.workers} {a.backend} worker(s)", file=sys.stderr)
                    report = run_batch(jobs, store, executor, progress=not (a.no_progress or a.json))
            except StoreError as exc:
                stored = store.count() - before
                raise UsageError(
                    f"{exc}; {stored} run(s) of this batch were stored and are kept, "
                    f"{todo - stored} were not: run the same command again to resume"
                ) from None
            for job, err in report.failed:
                print(f"bench: FAILED {'/'.join(job.label)} seed {job.seed}: {err}", file=sys.stderr)
        planned = {(j.config_key, j.seed) for j in jobs}  # not other seeds the file may hold for these configs
        rows = [r for r in store.rows({k for k, _ in planned}) if (r.job.config_key, r.seed) in planned]
    _report(
        a,
        rows,
        extra={
            "planned": len(jobs),
            "already_stored": len(jobs) - todo,
            "ran": report.ran if report else 0,
            "stored": report.stored if report else 0,
            "failed": len(report.failed) if report else 0,
        },
    )
    return 1 if report and report.failed else 0


def _summary_only(a: argparse.Namespace) -> int:
    from ..batch import ResultStore

    with ResultStore(a.db, readonly=True) as store:
        rows = store.rows()
    if not rows:
        raise UsageError(f"results database {str(a.db)!r} holds no runs")
    _report(a, rows)
    return 0


def _report(a: argparse.Namespace, rows: list[Any], extra: dict[str, Any] | None = None) -> None:
    from ..batch import format_pairs, format_table, pairwise, summarise, write_csv

    groups = summarise(rows)
    tests = pairwise(rows)
    written: list[str] = []
    try:
        if a.csv:
            write_csv(a.csv, groups)
            pairs_path = a.csv.with_name(a.csv.stem + "_pairwise.csv")
            write_csv(pairs_path, tests)
            written += [str(a.csv), str(pairs_path)]
        if a.plots:
            from ..batch.plots import write_plots

            written += [str(p) for p in write_plots(rows, groups, a.plots)]
    except OSError as exc:
        raise UsageError(f"cannot write {exc.filename!r}: {exc.strerror}") from None
    if a.json:
        print(
            json.dumps(
                {
                    **({"batch": extra} if extra else {}),
                    "summary": [asdict(g) for g in groups],
                    "pairwise": [asdict(t) for t in tests],
                    "files": written,
                }
            )
        )
        return
    print(format_table(groups))
    if tests:
        print("\nMann–Whitney U, two-sided (time: every run's simulated time, a failed cycle at the time limit):")
        print(format_pairs(tests))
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
