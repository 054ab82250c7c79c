"""``immunav train --method ppo``: a ``policy-v0`` model trained by Stable-Baselines3's PPO (:mod:`.ppo`).

    immunav train --method ppo --out ppo.npz --budget 500000 --seed 0 [--method-opt reward=progress ...]
    immunav run --arbiter policy --arbiter-opt model=ppo.npz

``--budget`` counts simulated decisions (agent steps over all sub-envs; default 500,000). ``--out`` must end in
``.npz``: the actor as ``policy-v0`` loads it, with the provenance block (``meta["provenance"]``: the command,
the settings, the held-out judgement, the versions) and the training's figures (``meta["training"]``).
``--resume`` goes on from ``FILE.state`` and gives the same model as an uninterrupted run. The held-out
judgement plays the policy as the ``policy`` arbiter (``immunav run``'s code path) on seeds ``0..N-1`` of the
plain scenario (its own time limit, the training's motion model, the default noise): the share of episodes
passed with its 95 % Wilson interval, the mean time of the passes, the collisions per episode.

``--method-opt robots=N`` (N > 1) trains one policy shared by the N robots of each arena through SuperSuit
(:mod:`.ppo_shared`); the held-out judgement then plays it as the arbiter of each of N robots in one arena
(``immunav run --robots N``) and judges per robot: the share of robots that passed, the mean time of their
passes, the collisions per robot-episode.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from dataclasses import replace
from typing import Any

import numpy as np

from immunav.framework.batch.summary import wilson_interval
from immunav.framework.cli import UsageError
from immunav.framework.cli.train import TrainMethod, check_out, state_path
from immunav.framework.plugins.config import coerce_field
from immunav.framework.validation import InputError

from .ppo import MAX_ROBOTS, PPO_OPTIONS, PPOSettings, describe_range, require_sb3, train_ppo

__all__ = ["METHOD", "judge", "play", "wilson"]

DEFAULT_BUDGET = 500_000
_SETTING_OPTIONS = {
    "scenario": "the training scenario (default: one-door-v0; the held-out runs are in it too)",
    "reward": "the env's reward: progress, fitness or success (default: progress)",
    "envs": "arenas side by side (default: 2)",
    "robots": f"robots per arena sharing the policy, through SuperSuit (1..{MAX_ROBOTS}, at most the scenario's; "
    "default: 1)",
    "max_cycles": "end training episodes after N decisions (default: the RL id's 100 s)",
    "motion": "dynamic or kinematic, in training and the held-out runs (default: the world's, dynamic)",
    "threads": "torch threads (default: 1)",
}
OPTIONS = {
    **_SETTING_OPTIONS,
    **{k: f"SB3 PPO's {k} ({describe_range(k)})" for k in PPO_OPTIONS},
    "judge_time_limit": "the held-out episodes' time limit, s (default: the scenario's)",
}


wilson = wilson_interval  # the held-out pass rate's 95 % interval (the batch summaries' own)


def judge(
    policy: Any,
    scenario: str,
    seeds: int,
    motion: str | None = None,
    time_limit: float | None = None,
    robots: int = 1,
) -> dict[str, Any]:
    """``policy`` (an :class:`~.mlp.MlpPolicy` or a model file) as the ``policy`` arbiter on seeds
    ``0..seeds-1`` of ``scenario`` as shipped (with ``motion`` and ``time_limit`` if given); with ``robots`` > 1,
    as the arbiter of each of that many robots in one arena (``immunav run --robots N``'s code path), judged per
    robot: the share of robots that passed, the mean time of their passes, the collisions per robot-episode."""
    per = play(policy, scenario, seeds, motion, time_limit, robots)
    passed = sum(m.passed for ms in per for m in ms)
    n = seeds * robots
    times = [m.time_s for ms in per for m in ms if m.passed]
    collisions = [m.collisions for ms in per for m in ms]
    lo, hi = wilson(passed, n)
    out: dict[str, Any] = {"eval_seeds": f"0-{seeds - 1}"}
    if robots > 1:
        out.update(robots=robots, robot_episodes=n, all_passed=sum(all(m.passed for m in ms) for ms in per))
    out.update(
        success_rate=passed / n,
        success_ci95=[round(lo, 3), round(hi, 3)],
        mean_time_s=round(float(np.mean(times)), 2) if times else None,
    )
    out["collisions_per_episode" if robots == 1 else "collisions_per_robot_episode"] = round(
        float(np.mean(collisions)), 3
    )
    return out


def play(
    policy: Any,
    scenario: str,
    seeds: int,
    motion: str | None = None,
    time_limit: float | None = None,
    robots: int = 1,
) -> list[list[Any]]:
    """Per seed ``0..seeds-1``, the :class:`~immunav.framework.RobotMetrics` of each of ``robots`` robots, each
    played by ``policy`` as its own ``policy`` arbiter in one arena of ``scenario``."""
    from immunav.framework import SimConfig, WorldConfig, run_episode, scenarios

    from .arbiter import PolicyArbiter, PolicyConfig

    base = SimConfig() if motion is None else SimConfig(world=WorldConfig(motion=motion))
    cfg = base if time_limit is None else replace(base, protocol=replace(base.protocol, time_limit=time_limit))
    scen = scenarios().create(scenario)

    def arbiter() -> PolicyArbiter:
        if hasattr(policy, "logits"):
            return PolicyArbiter(policy=policy)
        return PolicyArbiter(PolicyConfig(model=str(policy)))

    team = [arbiter() for _ in range(robots)]
    return [run_episode(scen, team if robots > 1 else team[0], seed, cfg).robots for seed in range(seeds)]


def settings_from(a: argparse.Namespace, options: dict[str, str]) -> tuple[PPOSettings, float | None]:
    """The training's settings from the shared flags and ``--method-opt``, and the held-out time limit."""
    unknown = sorted(set(options) - set(OPTIONS))
    if unknown:
        raise UsageError(f"unknown --method-opt {', '.join(unknown)} for --method ppo; valid: {', '.join(OPTIONS)}")
    kinds: dict[str, Any] = {"scenario": str, "reward": str, "envs": int, "max_cycles": int | None,
                             "motion": str | None, "threads": int, "robots": int}  # fmt: skip
    values: dict[str, Any] = {}
    ppo: dict[str, Any] = {}
    limit: float | None = None
    for key, text in options.items():
        if key in PPO_OPTIONS:
            ppo[key] = coerce_field(key, text, PPO_OPTIONS[key][0], " for --method ppo")
        elif key == "judge_time_limit":
            limit = coerce_field(key, text, float, " for --method ppo")
            if not 0 < limit <= 1e6:
                raise UsageError(f"--method-opt judge_time_limit must be in (0, 1e6] s, got {text!r}")
        else:
            values[key] = coerce_field(key, text, kinds[key], " for --method ppo")
    try:
        s = PPOSettings(steps=a.budget or DEFAULT_BUDGET, seed=a.seed, ppo=ppo, **values)
        from immunav.framework.plugins.registry import scenarios

        scen = scenarios().create(s.scenario)  # an unknown scenario is an error before anything runs
        if s.robots > scen.max_robots:
            raise InputError(f"robots must be 1..{scen.max_robots} for {s.scenario} (it holds at most "
                             f"{scen.max_robots}), got {s.robots}")  # fmt: skip
    except ValueError as exc:
        raise UsageError(f"--method ppo: {exc}") from None
    return s, limit


def _progress(a: argparse.Namespace, s: PPOSettings) -> tuple[Any, Any]:
    bar = None
    if not (a.no_progress or a.json) and sys.stderr.isatty():
        from tqdm import tqdm

        bar = tqdm(total=s.steps, unit="step", desc="train ppo", dynamic_ncols=True)

    def shown(steps: int) -> None:
        if bar is not None:
            bar.update(max(0, min(steps, s.steps) - bar.n))
        elif not (a.no_progress or a.json):
            print(f"train: {steps}/{s.steps} simulated decisions", file=sys.stderr, flush=True)

    return shown, bar


def _train(a: argparse.Namespace, options: dict[str, str]) -> int:
    require_sb3()
    s, limit = settings_from(a, options)
    if a.out.suffix != ".npz":
        raise UsageError(f"--out of --method ppo is a policy-v0 file: name it FILE.npz, got {str(a.out)!r}")
    check_out(a.out, a.resume)
    state = state_path(a.out)
    shown, bar = _progress(a, s)
    try:
        run = train_ppo(s, state, resume=a.resume, on_rollout=shown)
    finally:
        if bar is not None:
            bar.close()
    training = {k: v for k, v in run.result.items() if k != "curve"}
    net = run.policy(training=training)
    held = judge(net, s.scenario, a.holdout_seeds, s.motion, limit, s.robots) if a.holdout_seeds else {}
    net.meta["provenance"] = _provenance(a, s, run.result, held, limit)
    try:
        net.save(a.out)
    except OSError as exc:
        raise UsageError(
            f"cannot write {str(a.out)!r}: {exc.strerror}; the training is kept in {state}, add --resume once the "
            "path is writable"
        ) from None
    state.unlink(missing_ok=True)  # the file holds the result and its curve; a rerun starts afresh
    report = {"method": "ppo", "out": str(a.out), **training, "holdout": held}
    print(json.dumps(report) if a.json else _format(report))
    return 0


def _provenance(
    a: argparse.Namespace, s: PPOSettings, result: dict[str, Any], held: dict[str, Any], limit: Any
) -> dict:
    from immunav.framework import __version__

    return {
        "command": "immunav " + shlex.join(getattr(a, "argv", ["train"])),
        "method": "ppo",
        "settings": s.to_dict(),
        "budget_unit": "simulated decisions",
        "steps": result["steps"],
        "episodes_passed": result["episodes_passed"],
        "episodes_truncated": result["episodes_truncated"],
        "train_seeds_from": result["train_seeds_from"],
        "train_episodes_on_seeds_0_999": result["train_episodes_on_seeds_0_999"],
        "history": result["curve"],
        "holdout": {**held, "scenario": s.scenario, "motion": s.motion, "time_limit": limit} if held else {},
        "wall_s": result["wall_s"],
        "versions": result["versions"],
        "immunav": __version__,
        "git_commit": result["code"],
    }


def _format(rep: dict[str, Any]) -> str:
    robots = rep.get("robots_per_arena", 1)
    shared = f" ({robots} robots per arena, one shared policy)" if robots > 1 else ""
    line = (
        f"wrote {rep['out']}: PPO on {rep['env_id']}{shared}, {rep['steps']} simulated decisions "
        f"({rep['simulated_robot_s']:.0f} robot-seconds) in {rep['wall_s']:.1f} s wall; training episodes ended: "
        f"{rep['episodes_passed']} passed, {rep['episodes_truncated']} truncated"
    )
    h = rep["holdout"]
    if h:
        lo, hi = h["success_ci95"]
        mean = "-" if h["mean_time_s"] is None else f"{h['mean_time_s']:.1f} s"
        if robots > 1:
            line += (
                f"\nheld out ({rep['scenario']}, {robots} robots, seeds {h['eval_seeds']}): robots passed "
                f"{h['success_rate']:.0%} (95 % CI {lo:.0%}–{hi:.0%}; all {robots} in {h['all_passed']} arenas), "
                f"mean time of the passes {mean}, collisions per robot-episode {h['collisions_per_robot_episode']:.2f}"
            )
            return line
        line += (
            f"\nheld out ({rep['scenario']}, seeds {h['eval_seeds']}): passed {h['success_rate']:.0%} "
            f"(95 % CI {lo:.0%}–{hi:.0%}), mean time of the passes "
            f"{mean}, "
            f"collisions per episode {h['collisions_per_episode']:.2f}"
        )
    return line


METHOD = TrainMethod(
    "ppo",
    "PPO (Stable-Baselines3, the rl extra) of a policy-v0 model, judged on held-out seeds",
    budget_unit="simulated decisions (agent steps over all arenas; default 500000)",
    output="a policy-v0 model (FILE.npz; immunav run --arbiter policy --arbiter-opt model=FILE)",
    configure=lambda group: None,
    handler=_train,
    options=OPTIONS,
    budget_max=10**10,
)
