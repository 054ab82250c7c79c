"""Real-time factor of the simulation loop: full loop, bare physics, kinematic motion (issue 2 §12).

- **full**: one robot in ``one-door-v0`` with wheel dynamics, laser + sonar, antigens, door tracking and the
  ``random`` arbiter deciding at 10 Hz: everything ``immunav run`` does.
- **bare**: the same world rebuilt from the same seeds, stepped with *the very wheel commands the full loop
  applied* (recorded), and nothing else: no sensing, no arbitration, no bookkeeping. So the robot makes the same
  moves and contacts, and ``ratio = rtf_full / rtf_bare`` is the share of wall time that is physics.
- **kinematic**: the full loop with ``motion="kinematic"``.

RTF = simulated seconds per wall-clock second. Each figure is the median of ``--repeats`` runs over the same
episodes, measured side by side in one process. Targets (2-core CI machine): full >= 250x, ratio >= 0.6,
kinematic >= 1000x.

    python benchmarks/throughput.py [--episodes 6] [--repeats 3] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from dataclasses import replace

import pybullet as p

from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, scenarios

TARGETS = {"rtf_full": 250.0, "ratio": 0.6, "rtf_kinematic": 1000.0}


def _full(sim: Simulation, arbiter, seeds: list[int], record: list | None) -> tuple[float, float]:
    sim_s = 0.0
    t0 = time.perf_counter()
    for seed in seeds:
        obs = sim.reset(seed)
        arbiter.reset(sim.arbiter_rngs[0])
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
        cid, body = world.client, world._bodies[0]
        for c in cmds:
            p.setJointMotorControlArray(body, [0, 1], p.VELOCITY_CONTROL, targetVelocities=c, forces=force,
                                        physicsClientId=cid)
            for _ in range(substeps):
                p.stepSimulation(physicsClientId=cid)
        sim_s += len(cmds) * world.config.control_dt
    return sim_s, time.perf_counter() - t0


def run(episodes: int = 6, repeats: int = 3, seed: int = 0, time_limit: float = 120.0) -> dict:
    """Measure the three loops; returns the figures (RTFs are medians over ``repeats``)."""
    scenario = scenarios().create("one-door")
    arbiter = arbiters().create("random")
    seeds = list(range(seed, seed + episodes))
    base = SimConfig(time_limit=time_limit)
    dyn = Simulation(scenario, 1, base)
    kin = Simulation(scenario, 1, replace(base, world=replace(WorldConfig(), motion="kinematic")))
    full, bare, kinematic = [], [], []
    sim_s = 0.0
    try:
        _full(kin, arbiter, seeds[:1], None)  # warm-up: compiles the numba kernels (cached on disk after)
        for _ in range(repeats):
            recorded: list = []
            s, w = _full(dyn, arbiter, seeds, recorded)
            full.append(s / w)
            sim_s = s
            s, w = _bare(dyn, seeds, recorded)
            bare.append(s / w)
            s, w = _full(kin, arbiter, seeds, None)
            kinematic.append(s / w)
    finally:
        dyn.close()
        kin.close()
    out = {"rtf_full": statistics.median(full), "rtf_bare": statistics.median(bare),
           "rtf_kinematic": statistics.median(kinematic), "episodes": episodes, "repeats": repeats,
           "simulated_s_per_repeat": round(sim_s, 1)}
    out["ratio"] = out["rtf_full"] / out["rtf_bare"]
    return out


def _table(res: dict) -> str:
    rows = [("full loop (dynamic, laser+sonar, 10 Hz)", "rtf_full", "x"),
            ("bare physics (same commands replayed)", "rtf_bare", "x"),
            ("ratio full / bare", "ratio", ""),
            ("full loop, kinematic motion", "rtf_kinematic", "x")]
    lines = [f"{'loop':<44}{'figure':>10}{'target':>10}", "-" * 64]
    for label, key, unit in rows:
        tgt = TARGETS.get(key)
        tgt_s = f">= {tgt:g}" if tgt is not None else ""
        lines.append(f"{label:<44}{res[key]:>9.2f}{unit:1}{tgt_s:>10}")
    lines.append(f"({res['episodes']} episodes, {res['simulated_s_per_repeat']} simulated s per repeat, "
                 f"median of {res['repeats']})")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=120.0, help="cap per episode, simulated seconds")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    a = ap.parse_args(argv)
    res = run(a.episodes, a.repeats, a.seed, a.time_limit)
    print(json.dumps(res) if a.json else _table(res))


if __name__ == "__main__":
    main()
