"""``immunav run``: run episodes, or runs of cycles, of one arbiter in one scenario and print their metrics.

immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
            [--trace FILE] [--record FILE.gif|.mp4] [--plots DIR] [--gui [--speed X]]
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from ..plugins.config import parse_options
from ..plugins.registry import arbiters
from ..validation import MAX_SEED, check_writable
from . import Command, UsageError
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
from .seed_loop import each_run
from .team_options import add_team_arguments, run_team, team_requested
from .trace import TraceWriter, trace_header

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
        type=bounded(float, 0.1, maximum=60.0),
        default=None,
        metavar="F",
        help="--record: frames per second, 0.1 .. 60 (default: 10)",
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


def _check_watching(a: argparse.Namespace) -> None:
    if a.record is None:
        given = [f for f, v in (("--fps", a.fps), ("--size", a.size), ("--no-laser", a.no_laser)) if v]
        if given:
            raise UsageError(f"{', '.join(given)} set(s) the video of --record, which was not given")
    if a.speed is not None and not (a.gui or a.record):
        raise UsageError("--speed paces --gui or --record; give one of them")


def _check_outputs(a: argparse.Namespace) -> None:
    """--trace, --record and --plots can be written, before anything is built or run."""
    if a.trace is not None:
        check_writable(a.trace, "--trace file")
    if a.record is not None:
        check_writable(a.record, "--record file", makes_folders=True)
    if a.plots is not None:
        check_writable(a.plots, "--plots folder", folder=True)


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
    if a.seed + a.episodes - 1 > MAX_SEED:
        raise UsageError(f"--seed {a.seed} with --episodes {a.episodes} goes beyond the largest seed, {MAX_SEED}")
    _check_watching(a)
    _check_outputs(a)
    if team_requested(a):
        if a.record or a.gui or a.plots:
            raise UsageError(
                "--record, --gui and --plots show one robot's run; they do not take --robots or --team yet"
            )
        return run_team(a)
    cfg = sim_config_from_args(a)
    scen, arb = make_plugins(a)
    sim = make_simulation(scen, cfg)
    on_step, recorder = _observers(a)
    trace = TraceWriter(a.trace, trace_header(a, cfg)) if a.trace else None
    kept: list[dict[str, Any]] | None = [] if a.plots else None
    graphs: dict[int, Any] = {}
    try:
        results = _run_seeds(a, sim, cfg, arb, trace, kept, graphs, on_step)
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
    print(json.dumps({"summary": summary}) if a.json else _format_summary(summary, cfg.max_cycles == 1))
    return 0


def _run_seeds(
    a: argparse.Namespace,
    sim: Any,
    cfg: Any,
    arb: Any,
    trace: TraceWriter | None,
    kept: list[dict[str, Any]] | None,
    graphs: dict[int, Any],
    on_step: Callable[[Any], None] | None,
) -> list[dict[str, Any]]:
    """Every seed's run, one line each (a progress bar on a terminal); the metrics of each."""
    from tqdm import tqdm

    from ..batch.runner import progress_bar

    def fresh(i: int) -> Any:  # the first run's arbiter was built (and checked) with the scenario
        return arb if i == 0 else arbiters().create(a.arbiter, parse_options(a.arbiter_opt))

    results = []
    bar = progress_bar(a.episodes, "run", enabled=not a.json and a.episodes > 1, unit="run")  # on a terminal only
    say = print if bar.disable else lambda line, flush=True: tqdm.write(line, file=sys.stdout)
    runs = each_run(a, sim, cfg, fresh, f"arbiter {a.arbiter}", trace=trace, keep=kept, on_step=on_step)
    try:
        for seed, run_arb, res in runs:
            if kept is not None and callable(getattr(run_arb, "interaction_graph", None)):
                graphs[seed] = run_arb.interaction_graph()
                graphs[seed].graph["title"] = f"{a.arbiter}'s network at the end of the run of seed {seed}"
            m = res.metrics.as_dict()
            if res.arbiter_stats[0]:
                m["arbiter_stats"] = res.arbiter_stats[0]
            results.append(m)
            row = {"scenario": a.scenario, "arbiter": a.arbiter, "seed": seed, **m}
            if not a.json:
                say(_format_row(row) if cfg.max_cycles == 1 else _format_run(row), flush=True)
            elif a.episodes > 1:
                say(json.dumps(row), flush=True)
            bar.update(1)
    finally:
        bar.close()
    return results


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
