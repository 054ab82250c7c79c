"""``immunav run``: run episodes, or runs of cycles, of one arbiter in one scenario and print their metrics.

immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
            [--trace FILE] [--record FILE.gif|.mp4] [--plots DIR] [--gui [--speed X]]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import shlex
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from ..plugins.config import parse_options
from ..plugins.registry import arbiters, scenarios
from ..validation import MAX_SEED
from . import Command, UsageError
from .failures import RunFailure
from .options import (
    add_sim_arguments,
    bounded,
    file_path,
    make_plugins,
    make_simulation,
    positive_float,
    positive_int,
    seed_number,
    sim_config_from_args,
)
from .team_options import add_team_arguments, run_team, team_requested

__all__ = ["COMMAND"]


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    side = bounded(int, 64, maximum=4096)  # pixels
    if not sep:
        raise argparse.ArgumentTypeError(f"{text!r} is not WIDTHxHEIGHT (e.g. 480x480)")
    try:
        return side(w), side(h)
    except argparse.ArgumentTypeError as exc:
        raise argparse.ArgumentTypeError(f"{text!r}: {exc}") from None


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
    ap.add_argument(
        "--plots",
        type=Path,
        metavar="DIR",
        help="write trajectory, timeline (antigens, concentrations, winners) and network figures to DIR",
    )
    see = ap.add_argument_group("watching")
    see.add_argument(
        "--gui",
        action="store_true",
        help="watch in the PyBullet GUI at real time (or --speed), laser beams and the door estimate drawn "
        "(needs a display)",
    )
    see.add_argument(
        "--record",
        type=Path,
        metavar="FILE",
        help="write a top-down video: .gif, or .mp4 (pip install 'immunav[video]')",
    )
    see.add_argument(
        "--fps",
        type=bounded(float, 0.1, "must be a number from 0.1 to 60, got {v}"),
        default=None,
        metavar="F",
        help="--record: frames per second (default: 10)",
    )
    see.add_argument(
        "--size", type=_size, default=None, metavar="WxH", help="--record: frame size in pixels (default: 480x480)"
    )
    see.add_argument("--no-laser", action="store_true", help="--record: leave the laser fan out")
    see.add_argument(
        "--speed",
        type=positive_float,
        default=None,
        metavar="X",
        help="--gui: X times real time; --record: X simulated seconds per second of video (default: 1)",
    )
    add_team_arguments(ap)


class _TraceWriter:
    """Writes decision records as JSON lines (after a header line saying what ran) or CSV (columns fixed by the
    first record) to a temporary file beside ``path``, renamed to ``path`` by :meth:`commit`: a failed write
    leaves no half-written trace, and :meth:`flush` (after each run, before its result is printed) surfaces a
    full disk as one line, exit 2."""

    def __init__(self, path: Path, header: dict[str, Any]) -> None:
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
        if not self._csv:
            self._fh.write(json.dumps(header) + "\n")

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


def _header(a: argparse.Namespace, cfg: Any) -> dict[str, Any]:
    """What a trace's first line records: enough to rebuild the room and the arbiter (``immunav plot``)."""
    from ..batch.jobs import sim_config_to_dict
    from ..viz.plots import TRACE_FORMAT

    return {
        "immunav_trace": TRACE_FORMAT,
        "command": "immunav " + shlex.join(getattr(a, "argv", ["run"])),
        "scenario": scenarios().resolve(a.scenario),
        "scenario_options": parse_options(a.scenario_opt),
        "arbiter": arbiters().resolve(a.arbiter),
        "arbiter_options": parse_options(a.arbiter_opt),
        "sim": sim_config_to_dict(cfg),
    }


def _check_watching(a: argparse.Namespace) -> None:
    if a.record is None:
        given = [f for f, v in (("--fps", a.fps), ("--size", a.size), ("--no-laser", a.no_laser)) if v]
        if given:
            raise UsageError(f"{', '.join(given)} set(s) the video of --record, which was not given")
    if a.speed is not None and not (a.gui or a.record):
        raise UsageError("--speed paces --gui or --record; give one of them")


def _observers(a: argparse.Namespace) -> tuple[Callable[[Any], None] | None, Any]:
    """The ``on_step`` function of --gui and --record, and the recorder to close (or None)."""
    from ..viz.live import LiveView
    from ..viz.video import VideoError, VideoRecorder

    fns: list[Callable[[Any], None]] = []
    rec = None
    if a.record is not None:
        try:
            rec = VideoRecorder(
                a.record, fps=a.fps or 10.0, size=a.size or (480, 480), laser=not a.no_laser, speed=a.speed or 1.0
            )
        except VideoError as exc:
            raise UsageError(f"--record: {exc}") from None
        fns.append(rec)
    if a.gui:
        fns.append(LiveView(a.speed or 1.0))
    if not fns:
        return None, None
    if len(fns) == 1:
        return fns[0], rec

    def both(sim: Any) -> None:
        for fn in fns:
            fn(sim)

    return both, rec


def _run(a: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..batch.runner import progress_bar
    from ..runner.episode import run_cycles

    if a.seed + a.episodes - 1 > MAX_SEED:
        raise UsageError(f"--seed {a.seed} with --episodes {a.episodes} goes beyond the largest seed, {MAX_SEED}")
    _check_watching(a)
    if team_requested(a):
        if a.record or a.gui or a.plots:
            raise UsageError(
                "--record, --gui and --plots show one robot's run; they do not take --robots or --team yet"
            )
        return run_team(a)
    cfg = sim_config_from_args(a)
    scen, arb = make_plugins(a)
    single = cfg.max_cycles == 1
    sim = make_simulation(scen, cfg)
    on_step, recorder = _observers(a)
    trace = _TraceWriter(a.trace, _header(a, cfg)) if a.trace else None
    kept: list[dict[str, Any]] | None = [] if a.plots else None
    graphs: dict[int, Any] = {}
    results = []
    bar = progress_bar(a.episodes, "run", enabled=not a.json and a.episodes > 1, unit="run")  # on a terminal only
    say = print if bar.disable else lambda line, flush=True: tqdm.write(line, file=sys.stdout)
    try:
        for seed in range(a.seed, a.seed + a.episodes):
            if seed > a.seed:  # every run starts from the arbiter as configured: nothing learnt is carried over
                arb = arbiters().create(a.arbiter, parse_options(a.arbiter_opt))

            def tagged(rec: dict[str, Any], seed: int = seed) -> None:
                rec = {"seed": seed, **rec}
                if trace is not None:
                    trace(rec)
                if kept is not None:
                    kept.append(rec)

            try:
                res = run_cycles(
                    scen, arb, seed, cfg, trace=tagged if trace or kept is not None else None, sim=sim, on_step=on_step
                )
            except Exception as exc:
                if _is_input_error(exc):
                    raise
                raise RunFailure(f"seed {seed}, arbiter {a.arbiter} in scenario {a.scenario}") from exc
            if trace:
                trace.flush()  # a full disk is reported before this run's result is
            if kept is not None and callable(getattr(arb, "interaction_graph", None)):
                graphs[seed] = arb.interaction_graph()
                graphs[seed].graph["title"] = f"{a.arbiter}'s network at the end of the run of seed {seed}"
            m = res.metrics.as_dict()
            if res.arbiter_stats[0]:
                m["arbiter_stats"] = res.arbiter_stats[0]
            results.append(m)
            row = {"scenario": a.scenario, "arbiter": a.arbiter, "seed": seed, **m}
            if a.json:
                if a.episodes > 1:
                    say(json.dumps(row), flush=True)
            else:
                say(_format_row(row) if single else _format_run(row), flush=True)
            bar.update(1)
        if recorder is not None:
            recorder.close()  # a GIF is written here: its errors are the command's
        if trace:
            trace.commit()
    except OSError as exc:
        if recorder is None:
            raise
        why = exc.strerror or str(exc).splitlines()[0]
        raise UsageError(f"--record: cannot write {str(exc.filename or a.record)!r}: {why}") from None
    finally:
        bar.close()
        sim.close()
        if trace:
            trace.discard()
        if recorder is not None:
            recorder.close()
    written = [str(a.record)] if recorder is not None and recorder.frames else []
    if kept is not None:
        written += _plots(a, kept, graphs, scen)
    for w in written:
        print(f"wrote {w}", file=sys.stderr)
    if a.episodes == 1:
        if a.json:
            print(json.dumps({"scenario": a.scenario, "arbiter": a.arbiter, "seed": a.seed, **results[0]}))
        return 0
    summary = _summary(results, a)
    print(json.dumps({"summary": summary}) if a.json else _format_summary(summary, single))
    return 0


def _plots(a: argparse.Namespace, records: list[dict[str, Any]], graphs: dict[int, Any], scen: Any) -> list[str]:
    from ..viz.plots import arena_for, write_trace_plots

    try:
        files = write_trace_plots(
            records,
            a.plots,
            lambda seed: arena_for(scen, seed),
            graphs=graphs.get,
            label=f"{a.arbiter} in {a.scenario}",
        )
    except OSError as exc:
        raise UsageError(f"--plots: cannot write to {str(a.plots)!r}: {exc.strerror}") from None
    return [str(f) for f in files]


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
