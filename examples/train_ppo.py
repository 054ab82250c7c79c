"""Train Stable-Baselines3 PPO on immunav's envs with the libraries unchanged, then play it as ``policy-v0``.

    pip install -e '.[rl]'
    python examples/train_ppo.py --via gym --steps 200000 --out ppo.zip --export ppo.npz
    python examples/train_ppo.py --via supersuit --robots 4 --steps 20000
    immunav run --arbiter policy --arbiter-opt model=ppo.npz --seed 0

Two ways in, both ending episodes inside the run (by passing, and by truncation at the time limit):

- ``--via gym``: ``gymnasium.make_vec("immunav/OneDoor-v0", n)`` on the single-robot env (autoreset in the same
  step, as SB3 expects; :class:`GymVecEnv` hands it to SB3).
- ``--via supersuit``: the parallel env with ``finished="keep"`` (robots that pass stay as placeholders until
  the episode ends) through SuperSuit's ``pettingzoo_env_to_vec_env_v1`` + ``concat_vec_envs_v1``; every robot
  is one of SB3's environments, one shared policy. No ``black_death`` wrapper is needed (or wanted: see
  docs/plugins.md).

The default observation carries the action mask (``MultiInputPolicy`` sees it); PPO's hyperparameters are SB3's
defaults unless given. The result (``run`` returns it, ``--json`` prints it) gives the steps, the episodes that
ended by passing and by truncation, the simulated robot-seconds and the wall time of ``learn``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from importlib import metadata as md
from typing import Any

import gymnasium
import numpy as np
import supersuit as ss
import torch
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.utils import set_random_seed
from stable_baselines3.common.vec_env import VecEnv

from immunav.agents.policy import MlpPolicy
from immunav.framework import SimConfig, env_ids
from immunav.framework.batch import git_commit
from immunav.framework.envs.pz_env import parallel_env

__all__ = ["run", "GymVecEnv"]


def _unbatch(infos: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector infos (a dict of arrays with ``_key`` masks) as one dict per environment."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}", np.ones(n, bool))
        items = _unbatch(value, n) if isinstance(value, dict) else value
        for i in range(n):
            if mask[i]:
                out[i][key] = items[i]
    return out


class GymVecEnv(VecEnv):
    """A Gymnasium vector env with autoreset in the same step (what SB3 expects) as an SB3 ``VecEnv``: the
    final observation goes to ``infos[i]["terminal_observation"]``, truncation to ``"TimeLimit.truncated"``."""

    def __init__(self, venv: gymnasium.vector.VectorEnv) -> None:
        if venv.metadata.get("autoreset_mode") != AutoresetMode.SAME_STEP:
            raise ValueError("make the vector env with vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP}")
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, infos = self.venv.reset(seed=seeds)
        self.reset_infos = _unbatch(infos, self.num_envs)
        self._reset_seeds()
        return obs

    def step_async(self, actions) -> None:
        self._actions = actions

    def step_wait(self):
        obs, rew, term, trunc, infos = self.venv.step(self._actions)
        dones = np.logical_or(term, trunc)
        out = []
        for i, info in enumerate(_unbatch(infos, self.num_envs)):
            if dones[i]:  # this step's info is under final_info; the top level is the new episode's
                info = {
                    **info.get("final_info", {}),
                    "terminal_observation": info["final_obs"],
                    "TimeLimit.truncated": bool(trunc[i] and not term[i]),
                }
            out.append(info)
        return obs, rew.astype(np.float32), dones, out

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name, indices=None):
        if attr_name == "render_mode":
            return [self.venv.render_mode] * self.num_envs
        return list(self.venv.get_attr(attr_name))

    def set_attr(self, attr_name, value, indices=None) -> None:
        self.venv.set_attr(attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return list(self.venv.call(method_name, *args, **kwargs))

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs


class EpisodeCounter(BaseCallback):
    """Counts the episodes that end, by passing or by truncation (what every sub-environment reports)."""

    def __init__(self) -> None:
        super().__init__()
        self.passed = self.truncated = 0

    def _on_step(self) -> bool:
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if done:
                if info.get("passed"):
                    self.passed += 1
                else:
                    self.truncated += 1
        return True


def run(
    steps: int = 4096,
    via: str = "gym",
    scenario: str = "one-door-v0",
    *,
    envs: int = 2,
    robots: int = 2,
    seed: int = 0,
    max_cycles: int | None = None,
    motion: str | None = None,
    ppo: dict[str, Any] | None = None,
    out: str | None = None,
    export: str | None = None,
    threads: int = 1,
) -> dict[str, Any]:
    """Train PPO for ``steps`` agent steps via ``"gym"`` or ``"supersuit"``; save to ``out`` (SB3 ``.zip``)
    and ``export`` (``.npz`` for ``policy-v0``). ``max_cycles`` ends episodes after that many decisions."""
    torch.set_num_threads(threads)
    kwargs: dict[str, Any] = {}
    if max_cycles is not None:
        kwargs["max_cycles"] = max_cycles
    if motion is not None:
        kwargs["motion"] = motion
    gid = {v: k for k, v in env_ids().items()}[scenario]
    if via == "gym":
        venv: VecEnv = GymVecEnv(
            gymnasium.make_vec(gid, num_envs=envs, vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, **kwargs)
        )
        venv.seed(seed)
        robots_per_arena = 1
    elif via == "supersuit":
        penv = parallel_env(scenario, n_robots=robots, finished="keep", **kwargs)
        vec = ss.pettingzoo_env_to_vec_env_v1(penv)
        venv = ss.concat_vec_envs_v1(vec, envs, num_cpus=0, base_class="stable_baselines3")
        venv.venv.reset(seed=seed)  # seeds every arena; SB3's own resets continue each one's seeded stream
        penv.close()
        robots_per_arena = robots
    else:
        raise ValueError(f"via must be 'gym' or 'supersuit', got {via!r}")
    keys = list(getattr(venv.observation_space, "spaces", {}))
    params = {"verbose": 0, "seed": seed, "device": "cpu", **(ppo or {})}
    if via == "supersuit":  # SuperSuit's ConcatVecEnv has no seed(), which PPO(seed=...) calls: seed torch here
        set_random_seed(params.pop("seed"))
    model = PPO("MultiInputPolicy" if keys else "MlpPolicy", venv, **params)
    params["seed"] = seed
    counter = EpisodeCounter()
    code = git_commit()  # the tree trained from, read before a long run lets it change
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=counter)
    wall = time.perf_counter() - t0
    dt = SimConfig().world.control_dt
    result = {
        "via": via,
        "scenario": scenario,
        "env_id": gid,
        "steps": int(model.num_timesteps),
        "envs": envs,
        "robots_per_arena": robots_per_arena,
        "seed": seed,
        "episodes_passed": counter.passed,
        "episodes_truncated": counter.truncated,
        "simulated_robot_s": round(model.num_timesteps * dt, 1),
        "wall_s": round(wall, 1),
        "ppo": {k: v for k, v in params.items() if k not in ("verbose", "device")},
        "code": code,
        "versions": {name: md.version(name) for name in ("immunav", "stable_baselines3", "torch", "gymnasium")},
    }
    if out:
        model.save(out)
        result["out"] = out
    if export:
        probe = parallel_env(scenario, n_robots=1, **kwargs)  # what the policy sees (no physics is started)
        enc, cfg = probe.encoder, probe.sim.config
        probe.close()
        MlpPolicy.from_sb3(
            model,
            obs_type=enc.obs_type,
            action_mask=enc.action_mask,
            n_laser=enc.n_laser,
            n_sonar=enc.n_sonar,
            behaviour_set=cfg.behaviour_set,
            training={k: v for k, v in result.items() if k != "out"},
        ).save(export)
        result["export"] = export
    venv.close()
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4096, help="agent steps to train (default: %(default)s)")
    ap.add_argument("--via", choices=["gym", "supersuit"], default="gym")
    ap.add_argument("--scenario", default="one-door-v0")
    ap.add_argument("--envs", type=int, default=2, help="arenas side by side (default: %(default)s)")
    ap.add_argument("--robots", type=int, default=2, help="robots per arena with --via supersuit (default: 2)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-cycles", type=int, default=None, help="end episodes after N decisions")
    ap.add_argument("--motion", choices=["dynamic", "kinematic"], default=None)
    ap.add_argument("--n-steps", type=int, default=None, help="PPO n_steps per env (default: SB3's 2048)")
    ap.add_argument("--gamma", type=float, default=None, help="PPO discount (default: SB3's 0.99)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default: 1)")
    ap.add_argument("--out", default=None, help="save the SB3 model (.zip)")
    ap.add_argument("--export", default=None, help="export the policy for policy-v0 (.npz)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    for name in ("steps", "envs", "robots", "threads"):
        if getattr(a, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(a, name)}")
    ppo = {k: v for k, v in (("n_steps", a.n_steps), ("gamma", a.gamma)) if v is not None} or None
    res = run(
        a.steps,
        a.via,
        a.scenario,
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
    if a.json:
        print(json.dumps(res))
    else:
        print(
            f"PPO via {res['via']} on {res['env_id']}: {res['steps']} steps ({res['simulated_robot_s']:.0f} simulated "
            f"robot-seconds) in {res['wall_s']:.1f} s wall; episodes ended: {res['episodes_passed']} passed, "
            f"{res['episodes_truncated']} truncated"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
