"""``immunav run``: run episodes, or runs of cycles, of one arbiter in one scenario and print their metrics.

immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import statistics
import tempfile
from pathlib import Path
from typing import IO, Any

from ..plugins.config import parse_options
from ..plugins.registry import arbiters
from ..validation import MAX_SEED
from . import Command, UsageError
from .failures import RunFailure
from .options import (
    add_sim_arguments,
    file_path,
    make_plugins,
    make_simulation,
    positive_int,
    seed_number,
    sim_config_from_args,
)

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
        type=file_path,
        metavar="FILE",
        help="write every decision (antigens, arbiter internals, choice) to FILE: .csv or .jsonl",
    )
    ap.add_argument("--gui", action="store_true", help="open the PyBullet GUI (needs a display)")


class _TraceWriter:
    """Writes decision records as JSON lines or CSV (columns fixed by the first record) to a temporary file
    beside ``path``, renamed to ``path`` by :meth:`commit`: a failed write leaves no half-written trace, and
    :meth:`flush` (after each run, before its result is printed) surfaces a full disk as one line, exit 2."""

    def __init__(self, path: Path) -> None:
        if path.suffix not in (".csv", ".jsonl"):
            raise UsageError(f"--trace file must end in .csv or .jsonl, got {path.name!r}")
        if path.is_dir():
            raise UsageError(f"cannot write trace file {str(path)!r}: it is a folder")
        self.path = path
        self._tmp: str | None = None
        try:
            if path.exists() and not path.is_file():  # /dev/stdout, a FIFO: written directly
                self._fh: IO[str] = path.open("w", newline="")
            else:
                fd, self._tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=str(path.parent) or ".")
                self._fh = os.fdopen(fd, "w", newline="")
        except (OSError, ValueError) as exc:
            raise UsageError(
                f"cannot write trace file {str(path)!r}: {getattr(exc, 'strerror', None) or exc}"
            ) from None
        self._csv = path.suffix == ".csv"
        self._writer: csv.DictWriter | None = None

    def __call__(self, rec: dict[str, Any]) -> None:
        try:
            if not self._csv:
                self._fh.write(json.dumps(rec) + "\n")
                return
            flat = {k: (";".join(map(str, v)) if isinstance(v, (list, tuple)) else v) for k, v in rec.items()}
            if self._writer is None:
                self._writer = csv.DictWriter(self._fh, fieldnames=list(flat), extrasaction="ignore")
                self._writer.writeheader()
            self._writer.writerow(flat)
        except OSError as exc:
            self._fail(exc)

    def flush(self) -> None:
        try:
            self._fh.flush()
        except OSError as exc:
            self._fail(exc)

    def commit(self) -> None:
        """Flush, sync and rename the trace into place."""
        try:
            self._fh.flush()
            if self._tmp is not None:
                os.fsync(self._fh.fileno())
            self._fh.close()
            if self._tmp is not None:
                os.chmod(self._tmp, 0o666 & ~_umask())
                os.replace(self._tmp, self.path)
                self._tmp = None
        except OSError as exc:
            self._fail(exc)

    def discard(self) -> None:
        """Close and remove the temporary file (after a failure); safe to call twice."""
        with contextlib.suppress(OSError):
            self._fh.close()
        if self._tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(self._tmp)
            self._tmp = None

    def _fail(self, exc: OSError) -> None:
        self.discard()
        raise UsageError(f"cannot write trace file {str(self.path)!r}: {exc.strerror or exc}; nothing was written")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _run(a: argparse.Namespace) -> int:
    from ..runner.episode import run_cycles

    if a.seed + a.episodes - 1 > MAX_SEED:
        raise UsageError(f"--seed {a.seed} with --episodes {a.episodes} goes beyond the largest seed, {MAX_SEED}")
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

            try:
                res = run_cycles(scen, arb, seed, cfg, trace=tagged if trace else None, sim=sim)
            except Exception as exc:
                if _is_input_error(exc):
                    raise
                raise RunFailure(f"seed {seed}, arbiter {a.arbiter} in scenario {a.scenario}") from exc
            if trace:
                trace.flush()  # a full disk is reported before this run's result is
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
        if trace:
            trace.commit()
    finally:
        sim.close()
        if trace:
            trace.discard()
    if a.episodes == 1:
        if a.json:
            print(json.dumps({"scenario": a.scenario, "arbiter": a.arbiter, "seed": a.seed, **results[0]}))
        return 0
    summary = _summary(results)
    print(json.dumps({"summary": summary}) if a.json else _format_summary(summary, single))
    return 0


def _is_input_error(exc: BaseException) -> bool:
    """A usage error raised while running (a scenario that cannot place its robots, a mapping for the other
    behaviour set): reported as such, exit 2, not as a plugin failure."""
    from ..plugins.registry import PluginError
    from ..plugins.scenario import ScenarioError
    from ..sim.world import DisplayError
    from ..validation import InputError

    return isinstance(exc, (UsageError, InputError, PluginError, ScenarioError, DisplayError))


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


def _summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    times = [r["time_s"] for r in results]
    pass_times = [c["time_s"] for r in results for c in r["per_cycle"] if c["passed"]]
    cycles = sum(r["cycles"] for r in results)
    return {
        "runs": len(results),
        "cycles": cycles,
        "passes": sum(r["passes"] for r in results),
        "success_rate": sum(r["passes"] for r in results) / cycles if cycles else 0.0,
        "mean_time_s": statistics.fmean(times),
        "median_time_s": statistics.median(times),
        "mean_pass_time_s": statistics.fmean(pass_times) if pass_times else None,
        "collisions_per_run": statistics.fmean(r["collisions"] for r in results),
        "mean_fitness": statistics.fmean(r["fitness"] for r in results),
    }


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
