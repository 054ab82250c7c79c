"""The ``immunav`` command line.

    immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
    immunav plugins

Every user error (an unknown name, a bad number, an impossible setting) prints one line saying what is
allowed and exits with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import statistics
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from .behaviours import BEHAVIOUR_SETS
from .config import ConfigError, parse_options
from .registry import PluginError, arbiters, scenarios
from .scenario import ScenarioError
from .sensors import LaserSpec, SonarSpec
from .simulation import SimConfig, Simulation
from .world import DisplayError, WorldConfig

__all__ = ["main", "build_parser", "UsageError", "add_command"]

log = logging.getLogger(__name__)


class UsageError(Exception):
    """A mistake in what the user asked for: printed as one line, exit code 2."""


# Subcommands register here: name -> (configure parser, handler). Kept as a table so that modules adding a
# command (``graph``, ``bench``) need not edit the others.
_COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]] = {}


def add_command(name: str, help_text: str, configure: Callable[[argparse.ArgumentParser], None],
                handler: Callable[[argparse.Namespace], int]) -> None:
    """Register a subcommand of ``immunav``."""
    _COMMANDS[name] = (help_text, configure, handler)


# ---------------------------------------------------------------------------------------------- helpers
def _bounded(convert: Callable[[str], float], minimum: float, below: str) -> Callable[[str], Any]:
    """An argparse type: ``convert`` the text, refuse values under ``minimum`` with ``below`` (``{v}``: the text)."""
    noun = "whole number" if convert is int else "number"

    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a {noun}") from None
        if not minimum <= v < math.inf:  # also refuses NaN and infinity
            raise argparse.ArgumentTypeError(below.format(v=text))
        return v

    return parse


_positive_int = _bounded(int, 1, "must be >= 1, got {v}")
_positive_float = _bounded(float, 1e-300, "must be a finite number > 0, got {v}")
_seed = _bounded(int, 0, "seeds are >= 0, got {v}")
non_negative_float = _bounded(float, 0.0, "must be a finite number >= 0, got {v}")  # public: bench uses it too


def add_sim_arguments(ap: argparse.ArgumentParser) -> None:
    """The options that choose a scenario, an arbiter and simulation settings (shared by run and bench)."""
    ap.add_argument("--scenario", default="one-door-v0", help="scenario id (default: %(default)s)")
    ap.add_argument("--arbiter", default="random", help="arbiter id (default: %(default)s)")
    ap.add_argument("--scenario-opt", action="append", metavar="KEY=VALUE", default=[],
                    help="set a scenario option (repeatable)")
    ap.add_argument("--arbiter-opt", action="append", metavar="KEY=VALUE", default=[],
                    help="set an arbiter option (repeatable)")
    add_world_arguments(ap)


def _behaviour_set(text: str) -> str:
    if text not in BEHAVIOUR_SETS:
        raise argparse.ArgumentTypeError(f"unknown behaviour set {text!r}; valid: {', '.join(BEHAVIOUR_SETS)}")
    return text


def add_world_arguments(ap: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Behaviours, protocol, motion, sensing, noise and time limit: what :func:`sim_config_from_args` reads (run
    and bench)."""
    ap.add_argument("--behaviours", type=_behaviour_set, default="primitive", metavar="SET",
                    help="behaviour set: primitive (reach target steers by eq. 7, search turns on the spot) or "
                         "assisted (the two are planners) (default: %(default)s)")
    ap.add_argument("--cycles", type=_positive_int, default=None, metavar="K",
                    help="a run of K cycles, each from a fresh start pose, learning carried across (default: 1, "
                         "or as many as --budget-s allows)")
    ap.add_argument("--budget-s", type=_positive_float, default=None, metavar="T",
                    help="end the run after T simulated seconds in all (the paper's fixed time)")
    ap.add_argument("--motion", choices=["dynamic", "kinematic"], default="dynamic",
                    help="wheel dynamics or kinematic unicycle motion (default: %(default)s)")
    ap.add_argument("--sensing", choices=["planar", "pybullet"], default="planar",
                    help="planar ray caster or PyBullet rayTestBatch (default: %(default)s)")
    ap.add_argument("--laser-noise", type=non_negative_float, default=None, metavar="SIGMA",
                    help=f"laser noise std, m (default: {LaserSpec().noise_std})")
    ap.add_argument("--sonar-noise", type=non_negative_float, default=None, metavar="SIGMA",
                    help=f"sonar noise std, m (default: {SonarSpec().noise_std})")
    ap.add_argument("--wheel-noise", type=non_negative_float, default=None, metavar="FRACTION",
                    help=f"wheel speed noise std as a fraction (default: {WorldConfig().wheel_noise})")
    ap.add_argument("--laser-beams", type=_bounded(int, 3, "must be >= 3, got {v}"), default=None, metavar="N",
                    help=f"laser beams over its field of view (default: {LaserSpec().beams}; the paper's is 361)")
    ap.add_argument("--time-limit", type=non_negative_float, default=None, metavar="S",
                    help="one cycle's time limit, simulated seconds (default: the scenario's)")


def sim_config_from_args(a: argparse.Namespace) -> SimConfig:
    """A :class:`SimConfig` from the shared options; invalid values raise :class:`UsageError`."""
    try:
        laser, sonar = LaserSpec(), SonarSpec()
        if a.laser_noise is not None:
            laser = replace(laser, noise_std=a.laser_noise)
        if a.laser_beams is not None:
            laser = replace(laser, beams=a.laser_beams)
        if a.sonar_noise is not None:
            sonar = replace(sonar, noise_std=a.sonar_noise)
        world = WorldConfig(motion=a.motion, sensing=a.sensing, laser=laser, sonar=sonar,
                            gui=getattr(a, "gui", False),
                            **({"wheel_noise": a.wheel_noise} if a.wheel_noise is not None else {}))
        return SimConfig(world=world, time_limit=a.time_limit or None, behaviour_set=a.behaviours, cycles=a.cycles,
                         budget_s=a.budget_s)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def make_plugins(a: argparse.Namespace) -> tuple[Any, Any]:
    """(scenario, arbiter) instances from the shared options."""
    scen = scenarios().create(a.scenario, parse_options(a.scenario_opt))
    arb = arbiters().create(a.arbiter, parse_options(a.arbiter_opt))
    return scen, arb


def make_simulation(scenario: Any, config: SimConfig, n_robots: int = 1) -> Simulation:
    """A :class:`Simulation`; settings it cannot run (say, a laser with no beam in a sector) are a usage error."""
    try:
        return Simulation(scenario, n_robots, config)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


# ---------------------------------------------------------------------------------------------- run
def _configure_run(ap: argparse.ArgumentParser) -> None:
    add_sim_arguments(ap)
    ap.add_argument("--seed", type=_seed, default=0, help="seed of the (first) episode (default: 0)")
    ap.add_argument("--episodes", type=_positive_int, default=1, metavar="N",
                    help="run seeds seed .. seed+N-1 (one run of --cycles each) and print a summary (default: 1)")
    ap.add_argument("--json", action="store_true", help="print JSON (one object; with --episodes, one per "
                                                        "line then the summary)")
    ap.add_argument("--trace", type=Path, metavar="FILE",
                    help="write every decision (antigens, arbiter internals, choice) to FILE: .csv or .jsonl")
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
    from .episode import run_cycles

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
    summary = _summary(results)
    print(json.dumps({"summary": summary}) if a.json else _format_summary(summary, single))
    return 0


def _format_row(r: dict[str, Any]) -> str:
    status = "passed" if r["passed"] else "FAILED"
    return (f"seed {r['seed']:>4}  {status:<6}  time {r['time_s']:8.1f} s  collisions {r['collisions']:>3}  "
            f"path {r['path_m']:6.2f} m  L_f {r['fitness']:.3e}")


def _format_run(r: dict[str, Any]) -> str:
    per = "-" if r["mean_pass_time_s"] is None else f"{r['mean_pass_time_s']:.1f} s"
    return (f"seed {r['seed']:>4}  passes {r['passes']:>3}/{r['cycles']:<3}  time per pass {per:>8}  collisions "
            f"{r['collisions']:>3}  run {r['time_s']:8.1f} s ({r['time_s'] / 60:.1f} min)  L_f {r['fitness']:.3e}")


def _summary(results: list[dict[str, Any]]) -> dict[str, Any]:
    times = [r["time_s"] for r in results]
    pass_times = [c["time_s"] for r in results for c in r["per_cycle"] if c["passed"]]
    cycles = sum(r["cycles"] for r in results)
    return {"runs": len(results), "cycles": cycles, "passes": sum(r["passes"] for r in results),
            "success_rate": sum(r["passes"] for r in results) / cycles if cycles else 0.0,
            "mean_time_s": statistics.fmean(times), "median_time_s": statistics.median(times),
            "mean_pass_time_s": statistics.fmean(pass_times) if pass_times else None,
            "collisions_per_run": statistics.fmean(r["collisions"] for r in results),
            "mean_fitness": statistics.fmean(r["fitness"] for r in results)}


def _format_summary(s: dict[str, Any], single: bool = True) -> str:
    if single:
        return (f"summary: {s['runs']} episodes, passed {100 * s['success_rate']:.0f} %, mean time "
                f"{s['mean_time_s']:.1f} s (median {s['median_time_s']:.1f} s), collisions/episode "
                f"{s['collisions_per_run']:.2f}, mean L_f {s['mean_fitness']:.3e}")
    per = "-" if s["mean_pass_time_s"] is None else f"{s['mean_pass_time_s']:.1f} s"
    return (f"summary: {s['runs']} runs, {s['passes']}/{s['cycles']} cycles passed "
            f"({100 * s['success_rate']:.0f} %), time per pass {per}, mean run {s['mean_time_s']:.1f} s "
            f"({s['mean_time_s'] / 60:.1f} min), collisions/run {s['collisions_per_run']:.2f}, mean L_f "
            f"{s['mean_fitness']:.3e}")


# ---------------------------------------------------------------------------------------------- plugins
def _plugins(a: argparse.Namespace) -> int:
    """Every arbiter and scenario: id, version, origin, description; a plugin that failed, with its error."""
    for title, reg in (("arbiters", arbiters()), ("scenarios", scenarios())):
        print(f"{title}:")
        for info in reg.infos():
            version = "?" if info.version is None else f"v{info.version}"
            text = f"FAILED TO LOAD: {info.error}" if info.error else info.description
            print(f"  {info.id:<20} {version:<4} {info.origin:<28} {text}")
    return 0


add_command("run", "run episodes and print their metrics", _configure_run, _run)
add_command("plugins", "list arbiters and scenarios with their origin", lambda ap: None, _plugins)


# ---------------------------------------------------------------------------------------------- main
class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``immunav run: error: ...``) and exit code 2."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    _load_extra_commands()
    ap = _Parser(prog="immunav", description="Robots that find and pass a door, choosing "
                                 "behaviours through pluggable arbiters (idiotypic immune network, ...).")
    ap.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (help_text, configure, _handler) in _COMMANDS.items():
        sp = sub.add_parser(name, help=help_text, description=help_text)
        configure(sp)
    return ap


def _load_extra_commands() -> None:
    """Import the modules that add subcommands of their own (kept out of this module to keep it small)."""
    import importlib

    for mod in _EXTRA_COMMAND_MODULES:
        importlib.import_module(mod)


_EXTRA_COMMAND_MODULES: list[str] = ["immunav.framework.graph_cli", "immunav.framework.bench_cli"]


def main(argv: Sequence[str] | None = None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(a.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    handler = _COMMANDS[a.command][2]
    try:
        return handler(a)
    except (UsageError, ConfigError, PluginError, ScenarioError, DisplayError) as exc:
        print(f"immunav {a.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    # Run as ``python -m immunav.framework.cli``: this file is then ``__main__``, a second copy of the module
    # that the command modules (which import ``immunav.framework.cli``) do not register into. Use that one.
    from immunav.framework.cli import main as _main

    sys.exit(_main())
