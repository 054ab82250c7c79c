"""Real-time factor of the simulation loop: full loop, bare physics, kinematic motion; and swarms of up to 256.

- **full**: one robot in ``one-door-v0`` with wheel dynamics, laser + sonar, antigens, door tracking and the
  ``random`` arbiter deciding at 10 Hz: everything ``immunav run`` does. The same three figures (full, bare,
  ratio, kinematic) are also measured with the ``idiotypic`` arbiter on the same seeds (``idiotypic`` in the
  JSON): its episodes are short (it passes in ~7 s), so they weigh the per-episode setup more; see
  ``benchmarks/episodes.py`` for that workload in detail.
- **bare**: the same world rebuilt from the same seeds, stepped with *the very wheel commands the full loop
  applied* (recorded), and nothing else: no sensing, no arbitration, no bookkeeping. So the robot makes the same
  moves and contacts, and ``ratio = rtf_full / rtf_bare`` is the share of wall time that is physics.
- **kinematic**: the full loop with ``motion="kinematic"``.
- **361 beams**: the full loop with the paper's laser (361 beams, 0.5° apart; the default has 181, 1° apart),
  and the cost of that option as the ratio of the two.

RTF = simulated seconds per wall-clock second. Each figure is the median of ``--repeats`` runs over the same
episodes, measured side by side in one process. Targets (2-core CI machine): full >= 250x, ratio >= 0.6,
kinematic >= 1000x.

``--robots 1,16,64,256`` adds the multi-robot table: N robots with full sensing (each sees the others) and
``random`` arbiters in ``swarm-v0``, for both motion modes, ``--multi-seconds`` simulated seconds each; it
prints the real-time factor, robot-seconds per wall second (N × RTF) and the memory each robot adds
(:func:`memory_per_robot`: fresh processes, N robots against one). Every count runs
in the same enclosure, the smallest that holds the largest count: 3 m × 3 m with three doors (holds 64) or
6 m × 6 m with eight doors (holds 256). Targets: at 16 robots >= 10x with wheel dynamics and >= 100x
kinematic; at 64 robots >= 3x with wheel dynamics and >= 20x kinematic; at 256 robots >= 10x kinematic
(dynamic reported); robot-seconds per wall second at the largest count >= 0.5 of that at 1 robot.
``--multi-only`` skips the single-robot figures. (Robot-robot sensing is culled by distance and angle, :func:`~immunav.framework.sim.kernels.
robots_block_rays`, so it does not cost n² × rays; contacts come from PyBullet's broadphase.)

    python benchmarks/throughput.py [--episodes 6] [--repeats 3] [--robots 1,16,64,256] [--multi-only] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

from immunav.framework import Protocol, SimConfig, Simulation, WorldConfig, arbiters, scenarios
from immunav.framework.batch import progress_bar
from immunav.framework.sim.quiet import pybullet as p  # PyBullet without its banner

TARGETS = {"rtf_full": 250.0, "ratio": 0.6, "rtf_kinematic": 1000.0}
MULTI_TARGETS = {
    16: {"dynamic": 10.0, "kinematic": 100.0},
    64: {"dynamic": 3.0, "kinematic": 20.0},
    256: {"kinematic": 10.0},
}
SCALING_TARGET = 0.5
MAX_ROBOTS = 256
SMALL = {}  # swarm-v0 as shipped: 3 m x 3 m, three doors, holds 64
LARGE = {"width": 6.0, "depth": 6.0, "doors": 8}  # holds 256


_MEMORY_PROBE = """
import json, sys
from immunav.framework import SimConfig, Simulation, WorldConfig, scenarios
n, options = int(sys.argv[1]), json.loads(sys.argv[2])
sim = Simulation(scenarios().create("swarm-v0", options), n, SimConfig(world=WorldConfig(motion="kinematic")))
sim.reset(0)
with open("/proc/self/status") as f:
    print(next(int(line.split()[1]) for line in f if line.startswith("VmRSS:")) / 1024)
"""


def memory_per_robot(robots: list[int], options: dict) -> dict[int, float | None]:
    """MB each robot adds: the resident set size of a fresh process that has built and reset an N-robot world,
    less that of one with a 1-robot world, over N - 1 (Linux /proc; None elsewhere or for N = 1)."""
    if not Path("/proc/self/status").exists():
        return {n: None for n in robots}

    def rss(n: int) -> float:
        out = subprocess.run(
            [sys.executable, "-c", _MEMORY_PROBE, str(n), json.dumps(options)], capture_output=True, text=True
        )
        return float(out.stdout.strip()) if out.returncode == 0 else float("nan")

    one = rss(1)
    return {n: (rss(n) - one) / (n - 1) if n > 1 else None for n in robots}


def _full(sim: Simulation, arbiter, seeds: list[int], record: list | None) -> tuple[float, float]:
    sim_s = 0.0
    arbiter.setup(sim.arbiter_context)
    t0 = time.perf_counter()
    for seed in seeds:
        obs = sim.reset(seed)
        arbiter.reset(sim.arbiter_rng(0))
        cmds = [] if record is not None else None
        robot = sim.world.robots[0]
        while not sim.done():
            sim.step(behaviours={0: arbiter.decide(sim.observations[0])})
            if cmds is not None:
                cmds.append(robot.wheel_cmd.tolist())
        sim_s += sim.time
        if record is not None:
            record.append(cmds)
    del obs
    return sim_s, time.perf_counter() - t0


def _bare(sim: Simulation, seeds: list[int], recorded: list[list]) -> tuple[float, float]:
    world = sim.world
    force = [world.config.robot.motor_force] * 2
    substeps = world.config.substeps
    sim_s = 0.0
    t0 = time.perf_counter()
    for seed, cmds in zip(seeds, recorded):
        sim.reset(seed)
        cid, body = world.client, world.body(0)
        for c in cmds:
            p.setJointMotorControlArray(
                body, [0, 1], p.VELOCITY_CONTROL, targetVelocities=c, forces=force, physicsClientId=cid
            )
            for _ in range(substeps):
                p.stepSimulation(physicsClientId=cid)
        sim_s += len(cmds) * world.config.control_dt
    return sim_s, time.perf_counter() - t0


def run(episodes: int = 6, repeats: int = 3, seed: int = 0, time_limit: float = 120.0, progress: bool = False) -> dict:
    """Measure the three loops; returns the figures (RTFs are medians over ``repeats``)."""
    scenario = scenarios().create("one-door")
    arbiter = arbiters().create("random")
    immune = arbiters().create("idiotypic")
    seeds = list(range(seed, seed + episodes))
    base = SimConfig(protocol=Protocol(time_limit=time_limit))
    dyn = Simulation(scenario, 1, base)
    kin = Simulation(scenario, 1, replace(base, world=replace(WorldConfig(), motion="kinematic")))
    fine_world = WorldConfig()
    fine = Simulation(scenario, 1, replace(base, world=replace(fine_world, laser=replace(fine_world.laser, beams=361))))
    full, bare, kinematic, full361 = [], [], [], []
    i_full, i_bare, i_kin = [], [], []
    sim_s = 0.0
    try:
        _full(kin, arbiter, seeds[:1], None)  # warm-up: compiles the numba kernels (cached on disk after)
        bar = progress_bar(repeats, "throughput", enabled=progress, unit="repeat")
        for _ in range(repeats):
            recorded: list = []
            s, w = _full(dyn, arbiter, seeds, recorded)
            full.append(s / w)
            sim_s = s
            s, w = _bare(dyn, seeds, recorded)
            bare.append(s / w)
            s, w = _full(kin, arbiter, seeds, None)
            kinematic.append(s / w)
            s, w = _full(fine, arbiter, seeds, None)
            full361.append(s / w)
            recorded = []
            s, w = _full(dyn, immune, seeds, recorded)
            i_full.append(s / w)
            s, w = _bare(dyn, seeds, recorded)
            i_bare.append(s / w)
            s, w = _full(kin, immune, seeds, None)
            i_kin.append(s / w)
            bar.update(1)
        bar.close()
    finally:
        dyn.close()
        kin.close()
        fine.close()
    out = {
        "rtf_full": statistics.median(full),
        "rtf_bare": statistics.median(bare),
        "rtf_kinematic": statistics.median(kinematic),
        "rtf_full_361_beams": statistics.median(full361),
        "episodes": episodes,
        "repeats": repeats,
        "simulated_s_per_repeat": round(sim_s, 1),
    }
    out["ratio"] = out["rtf_full"] / out["rtf_bare"]
    idio = {"rtf_full": statistics.median(i_full), "rtf_bare": statistics.median(i_bare)}
    idio["ratio"] = idio["rtf_full"] / idio["rtf_bare"]
    idio["rtf_kinematic"] = statistics.median(i_kin)
    out["idiotypic"] = idio
    out["cost_361_beams"] = out["rtf_full"] / out["rtf_full_361_beams"]
    return out


def run_multi(
    robots: list[int], seconds: float = 30.0, repeats: int = 3, seed: int = 0, progress: bool = False
) -> dict:
    """RTF, robot-seconds per wall second (medians) and MB per robot for N robots in swarm-v0, per motion mode."""
    options = LARGE if max(robots) > 64 else SMALL
    scenario = scenarios().create("swarm-v0", options)
    out: dict = {
        "arena": {"width": scenario.config.width, "depth": scenario.config.depth, "doors": scenario.config.doors}
    }
    memory = memory_per_robot(robots, options)
    bar = progress_bar(2 * len(robots) * repeats, "robots", enabled=progress, unit="run")
    for motion in ("dynamic", "kinematic"):
        rows = []
        for n in robots:
            sim = Simulation(
                scenario,
                n,
                SimConfig(world=replace(WorldConfig(), motion=motion), protocol=Protocol(time_limit=seconds)),
            )
            arbs = [arbiters().create("random") for _ in range(n)]
            for a in arbs:
                a.setup(sim.arbiter_context)
            rtfs, robot_s = [], []
            try:
                for _ in range(repeats):
                    sim.reset(seed)
                    for k, a in enumerate(arbs):
                        a.reset(sim.arbiter_rng(k))
                    active_s = 0.0
                    t0 = time.perf_counter()
                    while not sim.done():
                        act = sim.active()
                        sim.step(behaviours={i: arbs[i].decide(sim.observations[i]) for i in act})
                        active_s += len(act) * sim.config.world.control_dt
                    wall = time.perf_counter() - t0
                    rtfs.append(sim.time / wall)
                    robot_s.append(active_s / wall)
                    bar.update(1)
            finally:
                sim.close()
            rows.append(
                {
                    "robots": n,
                    "rtf": statistics.median(rtfs),
                    "robot_s_per_s": statistics.median(robot_s),
                    "mb_per_robot": memory[n],
                }
            )
        base = rows[0]["robot_s_per_s"]
        for r in rows:
            r["scaling"] = r["robot_s_per_s"] / base
            target = MULTI_TARGETS.get(r["robots"], {}).get(motion)
            if target is not None:
                r["rtf_target"] = target
                r["meets_rtf_target"] = r["rtf"] >= target
        rows[-1]["meets_scaling_target"] = rows[-1]["scaling"] >= SCALING_TARGET
        out[motion] = rows
    bar.close()
    return out


def _multi_table(multi: dict) -> str:
    arena = multi["arena"]
    lines = [
        f"swarm-v0, {arena['width']:g} m x {arena['depth']:g} m, {arena['doors']} doors",
        f"{'motion':<10}{'robots':>7}{'RTF':>10}{'robot-s/s':>12}{'vs 1 robot':>12}{'MB/robot':>10}{'met':>6}",
        "-" * 67,
    ]
    for motion, rows in ((m, r) for m, r in multi.items() if m != "arena"):
        for r in rows:
            flags = [r[k] for k in ("meets_rtf_target", "meets_scaling_target") if k in r]
            met = ("yes" if all(flags) else "NO") if flags else ""
            lines.append(
                f"{motion:<10}{r['robots']:>7}{r['rtf']:>9.1f}x{r['robot_s_per_s']:>12.1f}{r['scaling']:>11.2f}x"
                f"{'-' if r['mb_per_robot'] is None else format(r['mb_per_robot'], '.3f'):>10}{met:>6}"
            )
    lines.append(
        "targets: RTF at 16 robots >= 10x dynamic, >= 100x kinematic; at 64 >= 3x dynamic, >= 20x kinematic; "
        "at 256 >= 10x kinematic; "
        f"robot-s/s at the most robots >= {SCALING_TARGET:g} of 1 robot's"
    )
    return "\n".join(lines)


def _table(res: dict) -> str:
    rows = [
        ("full loop (dynamic, laser+sonar, 10 Hz)", "rtf_full", "x"),
        ("bare physics (same commands replayed)", "rtf_bare", "x"),
        ("ratio full / bare", "ratio", ""),
        ("full loop, kinematic motion", "rtf_kinematic", "x"),
        ("full loop, 361-beam laser", "rtf_full_361_beams", "x"),
        ("cost of 361 beams (181-beam RTF / 361-beam)", "cost_361_beams", "x"),
    ]
    lines = [f"{'loop':<44}{'figure':>10}{'target':>10}", "-" * 64]
    for label, key, unit in rows:
        tgt = TARGETS.get(key)
        tgt_s = f">= {tgt:g}" if tgt is not None else ""
        lines.append(f"{label:<44}{res[key]:>9.2f}{unit:1}{tgt_s:>10}")
    im = res["idiotypic"]
    lines.append(
        f"{'idiotypic arbiter: full / bare / ratio / kinematic':<44}{im['rtf_full']:>8.0f}x / {im['rtf_bare']:.0f}x"
        f" / {im['ratio']:.2f} / {im['rtf_kinematic']:.0f}x"
    )
    lines.append(
        f"({res['episodes']} episodes, {res['simulated_s_per_repeat']} simulated s per repeat, "
        f"median of {res['repeats']})"
    )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=120.0, help="cap per episode, simulated seconds")
    ap.add_argument(
        "--robots", default=None, metavar="N,N,...", help="also measure N robots in swarm-v0, e.g. 1,16,64,256"
    )
    ap.add_argument("--multi-only", action="store_true", help="only the multi-robot table (needs --robots)")
    ap.add_argument("--multi-seconds", type=float, default=30.0, help="simulated seconds per multi-robot run")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = ap.parse_args(argv)
    robots = None
    if a.robots:
        try:
            robots = [int(x) for x in a.robots.split(",")]
        except ValueError:
            ap.error(f"--robots takes whole numbers separated by commas, got {a.robots!r}")
        if not robots or min(robots) < 1 or max(robots) > MAX_ROBOTS:
            ap.error(f"--robots: each count must be in 1..{MAX_ROBOTS} (swarm-v0 holds {MAX_ROBOTS}), got {a.robots!r}")
    if a.multi_only and not robots:
        ap.error("--multi-only needs --robots")
    res = {} if a.multi_only else run(a.episodes, a.repeats, a.seed, a.time_limit, progress=not a.json)
    if robots:
        res["multi"] = run_multi(robots, a.multi_seconds, a.repeats, a.seed, progress=not a.json)
    if a.json:
        print(json.dumps(res))
    else:
        if not a.multi_only:
            print(_table(res))
        if robots:
            print()
            print(_multi_table(res["multi"]))


if __name__ == "__main__":
    main()
