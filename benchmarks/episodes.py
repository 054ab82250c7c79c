"""Speed of the workload users run: many short idiotypic episodes (the paper's experiment, compare, bench sweeps,
offline training), against the bare-physics bound of exactly those episodes.

Measured in one process, one worker, side by side:

- **episodes/s**: single-pass idiotypic episodes of ``one-door-v0`` (seeds ``0..N-1``), each as a batch job runs
  one (:func:`immunav.framework.batch.run_job`'s path: a fresh arbiter from the registry, the process's reused
  :class:`~immunav.framework.Simulation` reset to the seed, decisions until the door is passed), with wheel
  dynamics and with kinematic motion;
- **bare**: the same episodes replayed with physics only, as ``throughput.py`` replays: each episode's world
  reset to its recorded start (:meth:`~immunav.framework.World.reset`, PyBullet's part of setting up an episode;
  no arena drawing, start sampling or sensing) and its wheel commands (recorded in the dynamic pass) applied with
  ``stepSimulation``, nothing else. ``ratio_to_bare_dynamic`` = (simulated s per wall s of the full workload) /
  (that of the replay). ``ratio_to_stepping_only`` is the stricter ratio to the stepping alone;
- **without decisions**: the same episodes through the whole simulation with their recorded wheel commands given
  (no arbiter, no behaviours), ``ratio_without_decisions`` to the bare replay: what the workload's ratio could
  reach if deciding cost nothing;
- **setup**: ``world_setup_ms``, the world's reset to a new start (:meth:`~immunav.framework.World.reset`), and
  ``setup_ms``, everything an episode does before its first decision (arbiter built and set up, simulation reset
  and first sensing);
- **decision**: ``decision_us``, one ``IdiotypicArbiter.decide`` (influence measurement on, as by default),
  timed over the observations of the dynamic episodes;
- **runs of cycles**: runs of ``--cycles`` cycles (the paper's protocol) per wall second, both motion modes;
- **memory**: RSS growth over ``--memory-episodes`` episodes in this process (half dynamic, half kinematic,
  alternating), after a warm-up of 200.

Each rate is the median over ``--repeats`` passes over the same seeds. Within a pass each workload episode is
followed at once by its replay, and each ratio is the median of the passes' own ratios, so that a machine whose
speed drifts (a shared VM) slows both sides of a ratio alike. Targets (2-core machine):
``ratio_to_bare_dynamic >= 0.75``, kinematic episodes/s >= 3× dynamic, ``world_setup_ms <= 2``,
``decision_us <= 10``, memory growth <= 20 MB.

    python benchmarks/episodes.py [--seeds 100] [--repeats 3] [--cycles 10] [--memory-episodes 10000] [--json]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

from immunav.framework import Protocol, SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.batch import progress_bar
from immunav.framework.runner.episode import run_cycles, run_episode
from immunav.framework.sim.quiet import pybullet as p  # PyBullet without its banner

BLOCK = 1  # seeds per block of workload followed by its bare replay: each episode, then its replay

TARGETS = {
    "ratio_to_bare_dynamic": (">=", 0.75),
    "kinematic_over_dynamic": (">=", 3.0),
    "world_setup_ms": ("<=", 2.0),
    "decision_us": ("<=", 10.0),
    "memory_growth_mb": ("<=", 20.0),
}


def _config(motion: str, cycles: int | None = None) -> SimConfig:
    return SimConfig(world=replace(WorldConfig(), motion=motion), protocol=Protocol(cycles=cycles))


def _episodes(sim: Simulation, seeds: list[int], record: list | None = None, obs: list | None = None) -> tuple:
    """Run one idiotypic episode per seed the way a batch job does; (simulated s, wall s)."""
    reg = arbiters()
    sim_s = 0.0
    t0 = time.perf_counter()
    for seed in seeds:
        arb = reg.create("idiotypic")
        if record is None:
            sim_s += run_episode(sim.scenario, arb, seed, sim.config, sim=sim).metrics.time_s
            continue
        cmds: list = []
        arb.setup(sim.arbiter_context)
        sim.reset(seed)
        arb.reset(sim.arbiter_rng(0))
        robot = sim.world.robots[0]
        cmds.append((sim.arena, robot.pose.copy()))
        while not sim.done():
            o = sim.observations[0]
            if obs is not None:
                obs.append(o)
            sim.step(behaviours={0: arb.decide(o)})
            cmds.append(robot.wheel_cmd.tolist())
        record.append(cmds)
        sim_s += sim.time
    return sim_s, time.perf_counter() - t0


def _bare(sim: Simulation, recorded: list[list]) -> tuple[float, float, float]:
    """The recorded episodes replayed with physics only: their world rebuilt at the same start (PyBullet's
    work to set up an episode) and their wheel commands stepped. (simulated s, wall s, wall s of stepping alone)"""
    world = sim.world
    force = [world.config.robot.motor_force] * 2
    substeps = world.config.substeps
    sim_s = wall = stepping = 0.0
    for (arena, start), *cmds in recorded:
        t0 = time.perf_counter()
        world.reset(arena, start[None, :], world.rng)
        cid, body = world.client, world.body(0)
        t1 = time.perf_counter()
        for c in cmds:
            p.setJointMotorControlArray(
                body, [0, 1], p.VELOCITY_CONTROL, targetVelocities=c, forces=force, physicsClientId=cid
            )
            for _ in range(substeps):
                p.stepSimulation(physicsClientId=cid)
        t2 = time.perf_counter()
        wall += t2 - t0
        stepping += t2 - t1
        sim_s += len(cmds) * world.config.control_dt
    return sim_s, wall, stepping


def _without_decisions(sim: Simulation, seeds: list[int], recorded: list[list]) -> tuple[float, float]:
    """The recorded episodes through the whole simulation with their wheel commands given (no arbiter, no
    behaviours: ``Simulation.step(wheels=...)``), each from its seed's reset; (simulated s, wall s). The commands
    recorded are the noisy ones and the world draws its noise on top again, so paths differ slightly: what is
    measured is what a step of the simulation costs when deciding costs nothing."""
    sim_s, t0 = 0.0, time.perf_counter()
    for seed, (_, *cmds) in zip(seeds, recorded):
        sim.reset(seed)
        for c in cmds:
            if sim.done():
                break
            sim.step(wheels={0: c})
        sim_s += sim.world.time
    return sim_s, time.perf_counter() - t0


def _setup_ms(sim: Simulation, seeds: list[int]) -> tuple[float, float]:
    """(world reset, everything before the first decision), mean ms per episode."""
    reg = arbiters()
    world, arena = sim.world, None
    t_world = t_all = 0.0
    for seed in seeds:
        t0 = time.perf_counter()
        arb = reg.create("idiotypic")
        arb.setup(sim.arbiter_context)
        sim.reset(seed)
        arb.reset(sim.arbiter_rng(0))
        t_all += time.perf_counter() - t0
        arena = sim.arena
        poses = [r.pose.copy() for r in world.robots]
        t0 = time.perf_counter()
        world.reset(arena, poses, world.rng)
        t_world += time.perf_counter() - t0
    n = len(seeds)
    return 1e3 * t_world / n, 1e3 * t_all / n


def _decision_us(sim: Simulation, observations: list) -> float:
    """Mean microseconds per decision over the recorded observations (best of three passes)."""
    arb = arbiters().create("idiotypic")
    arb.setup(sim.arbiter_context)
    arb.reset(sim.arbiter_rng(0))
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for o in observations:
            arb.decide(o)
        best = min(best, (time.perf_counter() - t0) / len(observations))
    return 1e6 * best


def _rss_mb() -> float:
    """This process's resident set size now (Linux: /proc), or its peak elsewhere."""
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024) if sys.platform == "darwin" else peak / 1024


def _memory(dyn: Simulation, kin: Simulation, episodes: int, bar=None) -> dict:
    reg = arbiters()
    sims = (dyn, kin)
    for i in range(200):
        s = sims[i % 2]
        run_episode(s.scenario, reg.create("idiotypic"), 50_000 + i, s.config, sim=s)
    before = _rss_mb()
    t0 = time.perf_counter()
    for i in range(episodes):
        s = sims[i % 2]
        run_episode(s.scenario, reg.create("idiotypic"), 100_000 + i, s.config, sim=s)
        if bar is not None and i % 100 == 99:
            bar.update(1)
    return {
        "memory_episodes": episodes,
        "rss_before_mb": round(before, 1),
        "rss_after_mb": round(_rss_mb(), 1),
        "memory_growth_mb": round(_rss_mb() - before, 1),
        "memory_wall_s": round(time.perf_counter() - t0, 1),
    }


def run(
    seeds: int = 100, repeats: int = 3, cycles: int = 10, memory_episodes: int = 10_000, progress: bool = False
) -> dict:
    """Measure everything in the module docstring; returns the figures (``progress``: a bar on a terminal)."""
    bar = progress_bar(repeats + memory_episodes // 100, "episodes", enabled=progress, unit="step")
    scenario = scenarios().create("one-door")
    ids = list(range(seeds))
    dyn = Simulation(scenario, 1, _config("dynamic"))
    kin = Simulation(scenario, 1, _config("kinematic"))
    dyn_c = Simulation(scenario, 1, _config("dynamic", cycles))
    kin_c = Simulation(scenario, 1, _config("kinematic", cycles))
    keys = (
        "dyn kin bare stepping dyn_rtf runs_dyn runs_kin ratio_bare ratio_stepping no_decisions_rtf ratio_no_decisions"
    )
    rates: dict[str, list[float]] = {k: [] for k in keys.split()}
    observations: list = []
    try:
        _episodes(kin, ids[:2])  # warm-up: numba kernels compiled (or loaded from the disk cache)
        _episodes(dyn, ids[:2])
        for rep in range(repeats):
            # The workload and its bare replay alternate in blocks of BLOCK seeds, so that a machine whose speed
            # drifts (a shared VM) slows both alike; the ratios are taken per pass, then their median.
            s = w = bs = bw = step_w = ns = nw = 0.0
            for k in range(0, seeds, BLOCK):
                recorded: list = []
                s_k, w_k = _episodes(dyn, ids[k : k + BLOCK], recorded, observations if rep == 0 else None)
                b_k, bw_k, st_k = _bare(dyn, recorded)
                n_k, nw_k = _without_decisions(dyn, ids[k : k + BLOCK], recorded)
                s, w, bs, bw, step_w = s + s_k, w + w_k, bs + b_k, bw + bw_k, step_w + st_k
                ns, nw = ns + n_k, nw + nw_k
            rates["dyn"].append(seeds / w)
            rates["dyn_rtf"].append(s / w)
            rates["bare"].append(bs / bw)
            rates["stepping"].append(bs / step_w)
            rates["ratio_bare"].append((s / w) / (bs / bw))
            rates["ratio_stepping"].append((s / w) / (bs / step_w))
            rates["no_decisions_rtf"].append(ns / nw)
            rates["ratio_no_decisions"].append((ns / nw) / (bs / bw))
            _, w = _episodes(kin, ids)
            rates["kin"].append(seeds / w)
            n_runs = max(1, seeds // cycles)
            for key, sim in (("runs_dyn", dyn_c), ("runs_kin", kin_c)):
                t0 = time.perf_counter()
                for seed in ids[:n_runs]:
                    run_cycles(scenario, arbiters().create("idiotypic"), seed, sim.config, sim=sim)
                rates[key].append(n_runs / (time.perf_counter() - t0))
            bar.update(1)
        world_ms, setup_ms = _setup_ms(dyn, ids)
        decision = _decision_us(dyn, observations)
        memory = _memory(dyn, kin, memory_episodes, bar) if memory_episodes else {}
    finally:
        bar.close()
        for s in (dyn, kin, dyn_c, kin_c):
            s.close()
    med = {k: statistics.median(v) for k, v in rates.items()}
    per_step = 1e6 * dyn.config.world.control_dt  # simulated us of one control step
    step_us, bare_us = per_step / med["dyn_rtf"], per_step / med["bare"]
    out = {
        "episodes_per_s_dynamic": round(med["dyn"], 2),
        "episodes_per_s_kinematic": round(med["kin"], 2),
        "kinematic_over_dynamic": round(med["kin"] / med["dyn"], 2),
        "rtf_dynamic": round(med["dyn_rtf"], 1),
        "rtf_bare_dynamic": round(med["bare"], 1),
        "ratio_to_bare_dynamic": round(med["ratio_bare"], 3),
        "rtf_stepping_only": round(med["stepping"], 1),
        "ratio_to_stepping_only": round(med["ratio_stepping"], 3),
        "ratio_to_bare_dynamic_passes": [round(r, 3) for r in rates["ratio_bare"]],
        "us_per_step_dynamic": round(step_us, 1),
        "us_per_step_bare": round(bare_us, 1),
        "overhead_us_per_step": round(bare_us / med["ratio_bare"] - bare_us, 1),  # as the reported ratio says
        "overhead_allowed_us_per_step": round(bare_us / TARGETS["ratio_to_bare_dynamic"][1] - bare_us, 1),
        "us_per_step_without_decisions": round(per_step / med["no_decisions_rtf"], 1),
        "ratio_without_decisions": round(med["ratio_no_decisions"], 3),
        "world_setup_ms": round(world_ms, 3),
        "setup_ms": round(setup_ms, 3),
        "decision_us": round(decision, 2),
        "runs_per_s_dynamic": round(med["runs_dyn"], 3),
        "runs_per_s_kinematic": round(med["runs_kin"], 3),
        "cycles_per_run": cycles,
        "seeds": seeds,
        "repeats": repeats,
        **memory,
    }
    out["meets_targets"] = {
        k: (out[k] >= v if op == ">=" else out[k] <= v) for k, (op, v) in TARGETS.items() if k in out
    }
    return out


def format_result(res: dict) -> str:
    rows = [
        ("episodes/s, wheel dynamics", "episodes_per_s_dynamic", ""),
        ("episodes/s, kinematic", "episodes_per_s_kinematic", ""),
        ("kinematic / dynamic", "kinematic_over_dynamic", "x"),
        ("real-time factor, dynamic workload", "rtf_dynamic", "x"),
        ("real-time factor, bare physics replay", "rtf_bare_dynamic", "x"),
        ("workload / bare physics (dynamic)", "ratio_to_bare_dynamic", ""),
        ("wall time of a control step, workload", "us_per_step_dynamic", " us"),
        ("wall time of a control step, bare replay", "us_per_step_bare", " us"),
        ("beyond the bare replay", "overhead_us_per_step", " us"),
        ("beyond it, allowed by the ratio's target", "overhead_allowed_us_per_step", " us"),
        ("control step, wheel commands given", "us_per_step_without_decisions", " us"),
        ("  its ratio to the bare replay", "ratio_without_decisions", ""),
        ("real-time factor, stepping alone", "rtf_stepping_only", "x"),
        ("workload / stepping alone", "ratio_to_stepping_only", ""),
        ("world setup per episode", "world_setup_ms", " ms"),
        ("setup before the first decision", "setup_ms", " ms"),
        ("one idiotypic decision", "decision_us", " us"),
        (f"runs of {res['cycles_per_run']} cycles/s, dynamic", "runs_per_s_dynamic", ""),
        (f"runs of {res['cycles_per_run']} cycles/s, kinematic", "runs_per_s_kinematic", ""),
    ]
    if "memory_growth_mb" in res:
        rows.append((f"RSS growth over {res['memory_episodes']} episodes", "memory_growth_mb", " MB"))
    lines = [f"{'figure':<44}{'value':>12}{'target':>10}{'met':>6}", "-" * 72]
    for label, key, unit in rows:
        tgt = TARGETS.get(key)
        t = f"{tgt[0]} {tgt[1]:g}" if tgt else ""
        met = ("yes" if res["meets_targets"][key] else "NO") if tgt else ""
        lines.append(f"{label:<44}{res[key]:>9.3g}{unit:<3}{t:>10}{met:>6}")
    lines.append(
        f"(one-door-v0, idiotypic, seeds 0..{res['seeds'] - 1}, one worker, median of {res['repeats']} passes)"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100, help="episodes per pass (default 100)")
    ap.add_argument("--repeats", type=int, default=3, help="passes; rates are their medians (default 3)")
    ap.add_argument("--cycles", type=int, default=10, help="cycles per run for the runs-of-cycles figure")
    ap.add_argument("--memory-episodes", type=int, default=10_000, help="episodes of the memory check (0: skip it)")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = ap.parse_args(argv)
    for name in ("seeds", "repeats", "cycles"):
        if getattr(a, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(a, name)}")
    if a.memory_episodes < 0:
        ap.error(f"--memory-episodes must be >= 0, got {a.memory_episodes}")
    res = run(a.seeds, a.repeats, a.cycles, a.memory_episodes, progress=not a.json)  # a bar on a terminal only
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    main()
