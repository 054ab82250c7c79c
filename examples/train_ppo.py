"""Train Stable-Baselines3 PPO on immunav's envs with the libraries unchanged, evaluate it, and export it for
``policy-v0``.

    pip install -e '.[rl]'
    python examples/train_ppo.py --reward progress --steps 500000 --seed 0 --out ppo.zip --export ppo.npz \\
        --eval-seeds 100
    python examples/train_ppo.py --via supersuit --robots 4 --steps 20000
    immunav run --arbiter policy --arbiter-opt model=ppo.npz --seed 0

Training (``--via gym``, the default) is ``immunav train --method ppo`` with the same settings (the same model
for the same seed: :mod:`immunav.agents.policy.ppo`): ``gymnasium.make_vec("immunav/OneDoorRL-v0", n)`` (the
learner's defaults: 100 s episodes, normalised flat observations; ``--reward`` picks the reward option) through
the package's Stable-Baselines3 adapter (:func:`immunav.framework.envs.make_sb3_vec`), with ``MlpPolicy`` and
SB3's default PPO hyperparameters: the script sets only the seed, the device (CPU) and torch's threads. ``--via
supersuit --robots N`` is ``immunav train --method ppo --method-opt robots=N``: one policy shared by the N robots
of each arena, through SuperSuit (:mod:`immunav.agents.policy.ppo_shared`).

Seeds: training arenas come from seeds ``1000 + 1000·seed`` onwards (one stream per sub-env), never from the
evaluation seeds. ``--eval-seeds N`` plays the exported policy as the ``policy`` arbiter (``immunav run``'s
code path) on seeds ``0 … N−1`` of the plain scenario (its own 1000 s limit, the default noise and dynamics) and
prints, last, one JSON line: ``success_rate`` (with its 95 % Wilson interval), ``mean_time_s`` (of the passes),
``collisions_per_episode``. ``--curve FILE`` writes the passes per rollout against frames (JSON), ``--figure
FILE`` draws them.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from typing import Any

from immunav.agents.policy.ppo import PPORun, PPOSettings, make_counter, train_ppo
from immunav.agents.policy.train_method import judge, wilson
from immunav.framework.envs.sb3 import SB3VecEnv as GymVecEnv

__all__ = ["run", "evaluate", "wilson", "GymVecEnv"]  # and EpisodeCounter, made on first use

log = logging.getLogger("train_ppo")


def __getattr__(name: str) -> Any:
    if name == "EpisodeCounter":  # the method's callback (importing it imports Stable-Baselines3)
        return type(make_counter())
    raise AttributeError(name)


def evaluate(
    model_path: str, scenario: str = "one-door-v0", seeds: int = 100, motion: str | None = None, robots: int = 1
) -> dict:
    """The exported policy as the ``policy`` arbiter (of each of ``robots`` robots in one arena) on seeds
    0 … seeds−1 of ``scenario`` as shipped (the held-out judgement of ``immunav train --method ppo``)."""
    return judge(model_path, scenario, seeds, motion, robots=robots)


def run(
    steps: int = 4096,
    via: str = "gym",
    scenario: str = "one-door-v0",
    *,
    reward: str = "progress",
    envs: int = 2,
    robots: int = 2,
    seed: int = 0,
    max_cycles: int | None = None,
    motion: str | None = None,
    ppo: dict[str, Any] | None = None,
    out: str | None = None,
    export: str | None = None,
    threads: int = 1,
    env_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train PPO for ``steps`` agent steps on ``scenario``'s RL id; save to ``out`` (SB3 ``.zip``) and
    ``export`` (``.npz`` for ``policy-v0``). ``env_options`` override the RL id's defaults. ``via="gym"`` is
    ``immunav train --method ppo`` (:func:`immunav.agents.policy.ppo.train_ppo`) with these settings, and
    ``via="supersuit"`` is the same with ``--method-opt robots=N`` (``robots`` robots per arena, one policy)."""
    if via not in ("gym", "supersuit"):
        raise ValueError(f"via must be 'gym' or 'supersuit', got {via!r}")
    if via == "supersuit" and robots < 2:
        raise ValueError(f"via='supersuit' shares the policy between the robots of an arena: robots >= 2, got {robots}")
    settings = PPOSettings(
        scenario=scenario,
        reward=reward,
        steps=steps,
        envs=envs,
        seed=seed,
        max_cycles=max_cycles,
        motion=motion,
        ppo=dict(ppo or {}),
        env_options=dict(env_options or {}),
        threads=threads,
        robots=robots if via == "supersuit" else 1,
    )
    trained = train_ppo(settings)
    result = dict(trained.result)
    _save(trained, result, out, export)
    return result


def _save(trained: PPORun, result: dict[str, Any], out: str | None, export: str | None) -> None:
    if out:
        trained.model.save(out)
        result["out"] = out
    if export:
        trained.export(export, training={k: v for k, v in result.items() if k not in ("out", "curve")})
        result["export"] = export


def plot_curve(curve: list[dict[str, int]], path: str, title: str) -> None:
    """Passes per rollout (as a share of the episodes that ended in it) against frames."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frames = [p["frames"] for p in curve]
    share = [p["passed"] / p["ended"] if p["ended"] else 0.0 for p in curve]
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(frames, share, marker=".", lw=1)
    ax.set_xlabel("frames (decisions)")
    ax.set_ylabel("episodes passed / ended\nper rollout")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4096, help="agent steps to train (default: %(default)s)")
    ap.add_argument("--reward", choices=["fitness", "progress", "success"], default="progress")
    ap.add_argument("--via", choices=["gym", "supersuit"], default="gym")
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument("--envs", type=int, default=2, help="arenas side by side (default: %(default)s)")
    ap.add_argument("--robots", type=int, default=2, help="robots per arena with --via supersuit (default: 2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-cycles", type=int, default=None, help="end training episodes after N decisions")
    ap.add_argument("--motion", choices=["dynamic", "kinematic"], default=None)
    ap.add_argument("--n-steps", type=int, default=None, help="PPO n_steps per env (default: SB3's 2048)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default: 1)")
    ap.add_argument("--out", default=None, help="save the SB3 model (.zip)")
    ap.add_argument("--export", default=None, help="export the policy for policy-v0 (.npz)")
    ap.add_argument("--eval-seeds", type=int, default=0, help="evaluate the export on seeds 0..N-1; JSON last")
    ap.add_argument("--curve", default=None, help="write the training curve (JSON)")
    ap.add_argument("--figure", default=None, help="draw the training curve (PNG)")
    ap.add_argument("--json", action="store_true", help="print the training result as JSON")
    a = ap.parse_args(argv)
    for name in ("steps", "envs", "robots", "threads"):
        if getattr(a, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(a, name)}")
    if a.eval_seeds < 0 or a.eval_seeds > 10_000:
        ap.error(f"--eval-seeds must be 0..10000, got {a.eval_seeds}")
    if a.eval_seeds and not a.export:
        ap.error("--eval-seeds plays the exported policy: give --export FILE.npz")
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(message)s", stream=sys.stderr)
    log.setLevel(logging.INFO)  # the curve as it is drawn; the library's own INFO lines stay quiet
    ppo = {"n_steps": a.n_steps} if a.n_steps is not None else None
    res = run(
        a.steps,
        a.via,
        a.scenario,
        reward=a.reward,
        envs=a.envs,
        robots=a.robots,
        seed=a.seed,
        max_cycles=a.max_cycles,
        motion=a.motion,
        ppo=ppo,
        out=a.out,
        export=a.export,
        threads=a.threads,
    )
    if a.curve:
        with open(a.curve, "w") as f:
            json.dump({k: v for k, v in res.items()}, f, indent=1)
    if a.figure:
        plot_curve(res["curve"], a.figure, f"PPO on {res['env_id']} (reward={a.reward}, seed {a.seed})")
    if a.json:
        print(json.dumps({k: v for k, v in res.items() if k != "curve"}))
    else:
        print(
            f"PPO via {res['via']} on {res['env_id']}: {res['steps']} steps ({res['simulated_robot_s']:.0f} simulated "
            f"robot-seconds) in {res['wall_s']:.1f} s wall; episodes ended: {res['episodes_passed']} passed, "
            f"{res['episodes_truncated']} truncated"
        )
    if a.eval_seeds:
        t0 = time.perf_counter()
        ev = evaluate(a.export, a.scenario, a.eval_seeds, a.motion, a.robots if a.via == "supersuit" else 1)
        ev["eval_wall_s"] = round(time.perf_counter() - t0, 1)
        print(json.dumps({**ev, "steps": res["steps"], "train_wall_s": res["wall_s"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
