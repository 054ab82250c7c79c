"""PPO (Stable-Baselines3) on the package's envs for ``policy-v0``, resumable from data-only checkpoints.

    from immunav.agents.policy.ppo import PPOSettings, train_ppo
    run = train_ppo(PPOSettings(steps=100_000, seed=0), state=Path("ppo.npz.state"))
    run.export("ppo.npz", training=run.result)

The learner is SB3's ``PPO("MlpPolicy", ...)`` with SB3's default hyperparameters (``ppo`` overrides some of
them) on ``gymnasium.make_vec(<scenario's RL id>, envs)`` through :func:`immunav.framework.envs.make_sb3_vec`;
the budget ``steps`` counts simulated decisions (agent steps over all sub-envs, SB3's ``total_timesteps``).
Training arenas: sub-env k starts at seed ``1000 + 1000·seed + k`` and draws its next episodes' seeds from that
seed's stream, so they never are the held-out seeds ``0..N-1`` but by a draw of odds ``N/2³¹`` per episode
(counted: ``train_episodes_on_seeds_0_999``).

**Checkpoints** (``state``) are written at every rollout boundary, as one ``.npz`` read without pickle
(``docs/security.md``): the policy's and the optimiser's tensors as arrays, the random states (torch's, NumPy's,
Python's, the action space's), the step count, and per sub-env its episode's seed, its seed stream and the
actions since that episode began; a resumed run rebuilds each sub-env by replaying them (the simulation is
deterministic given its seed), checks the observation it reaches against the one saved, and goes on exactly as
the uninterrupted run would (same final weights: tested). Needs the ``rl`` extra.
"""

from __future__ import annotations

import io
import json
import logging
import random
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata as md
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework.errors import DataError
from immunav.framework.validation import MAX_COUNT, MAX_SEED, InputError, atomic_write

from ._replay import MAX_REPLAY
from ._replay import obs_parts as _obs_parts

__all__ = [
    "PPOSettings",
    "PPORun",
    "PPO_OPTIONS",
    "describe_range",
    "TRAIN_SEED_BASE",
    "train_ppo",
    "make_counter",
    "require_sb3",
]

log = logging.getLogger(__name__)

TRAIN_SEED_BASE = 1000  # training arenas: seeds >= 1000; held-out judgement: 0 .. N-1 (N <= 1000)
STATE_FORMAT = "immunav-ppo-state-v1"
MAX_STATE_BYTES = 512 * 1024 * 1024
MAX_ENVS = 256
MAX_ROBOTS = 16  # robots per arena sharing one policy (``robots``); a scenario may hold fewer
#: SB3 PPO keywords that ``ppo`` may override: (type, minimum, maximum); numbers only, nothing that runs code.
PPO_OPTIONS: dict[str, tuple[type, float, float]] = {
    "n_steps": (int, 2, 1 << 20),
    "batch_size": (int, 2, 1 << 24),
    "n_epochs": (int, 1, 1000),
    "learning_rate": (float, 0.0, 1.0),
    "gamma": (float, 0.0, 1.0),
    "gae_lambda": (float, 0.0, 1.0),
    "clip_range": (float, 0.0, 10.0),
    "ent_coef": (float, 0.0, 10.0),
    "vf_coef": (float, 0.0, 10.0),
    "max_grad_norm": (float, 0.0, 1e6),
}


def describe_range(key: str) -> str:
    """What :data:`PPO_OPTIONS` allows for ``key``, in words: ``"a whole number 2..1048576"``."""
    kind, low, high = PPO_OPTIONS[key]
    return f"a whole number {int(low)}..{int(high)}" if kind is int else f"a number {low:g}..{high:g}"


def require_sb3() -> None:
    """An :class:`InputError` naming the extra when Stable-Baselines3 (or torch) is not installed."""
    try:
        import stable_baselines3  # noqa: F401
        import torch  # noqa: F401
    except ImportError as exc:
        raise InputError(
            f"PPO training needs Stable-Baselines3 and torch, the 'rl' extra: pip install 'immunav[rl]' ({exc})"
        ) from None


@dataclass(frozen=True)
class PPOSettings:
    """What a PPO training is: the same settings and seed give the same model, with or without resuming."""

    scenario: str = "one-door-v0"
    reward: str = "progress"
    steps: int = 500_000
    envs: int = 2
    seed: int = 0
    max_cycles: int | None = None
    motion: str | None = None
    ppo: dict[str, Any] = field(default_factory=dict)
    env_options: dict[str, Any] = field(default_factory=dict)
    threads: int = 1
    robots: int = 1

    def __post_init__(self) -> None:
        limits = (("steps", 1, 10**10), ("envs", 1, MAX_ENVS), ("threads", 1, 256), ("robots", 1, MAX_ROBOTS))
        for name, lo, hi in limits:
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise InputError(f"{name} must be a whole number {lo}..{hi}, got {v!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < 2**32:
            # SB3 seeds NumPy's global generator with it (np.random.seed), which takes seeds below 2**32
            raise InputError(f"seed must be a whole number 0..{2**32 - 1} for PPO, got {self.seed!r}")
        if self.max_cycles is not None and not (isinstance(self.max_cycles, int) and 1 <= self.max_cycles <= MAX_COUNT):
            raise InputError(f"max_cycles must be a whole number 1..{MAX_COUNT} or None, got {self.max_cycles!r}")
        if self.motion not in (None, "dynamic", "kinematic"):
            raise InputError(f"motion must be 'dynamic' or 'kinematic', got {self.motion!r}")
        for key, value in self.ppo.items():
            if key not in PPO_OPTIONS:
                raise InputError(f"unknown PPO option {key!r}; valid: {', '.join(PPO_OPTIONS)}")
            kind, low, high = PPO_OPTIONS[key]
            ok = (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and (kind is float or type(value) is int)
            )
            if not ok or not low <= value <= high:
                raise InputError(f"PPO option {key} must be {describe_range(key)}, got {value!r}")
        if self.env_options.get("action_type", "behaviour") != "behaviour":
            raise InputError("the ppo method trains behaviour choices (what policy-v0 plays): action_type='behaviour'")

    @property
    def first_seed(self) -> int:
        """Sub-env k's first training arena is seed ``first_seed + k``."""
        return TRAIN_SEED_BASE + 1000 * self.seed

    def env_kwargs(self) -> dict[str, Any]:
        """The RL id's keyword arguments (over :data:`~immunav.framework.envs.RL_DEFAULTS`)."""
        kwargs: dict[str, Any] = {"reward": self.reward, **self.env_options}
        if self.max_cycles is not None:
            kwargs["max_cycles"] = self.max_cycles
        if self.motion is not None:
            kwargs["motion"] = self.motion
        return kwargs

    def to_dict(self) -> dict[str, Any]:
        """The settings as plain data; ``robots`` is left out when it is 1, so a one-robot training's settings
        have the same keys in every version (its states resume, its files compare)."""
        out = asdict(self)
        if out["robots"] == 1:
            del out["robots"]
        return out


def make_counter() -> Any:
    """An :class:`EpisodeCounter` (a Stable-Baselines3 callback: made here so importing this module does not
    import SB3)."""
    return _callbacks()[0]()


def _callbacks() -> tuple[type, type]:
    from stable_baselines3.common.callbacks import BaseCallback

    class EpisodeCounter(BaseCallback):
        """Counts the episodes that end, by passing or by truncation, and keeps the passes per rollout (the curve)."""

        def __init__(self) -> None:
            super().__init__()
            self.passed = self.truncated = 0
            self._roll_passed = self._roll_ended = 0
            self.curve: list[dict[str, int]] = []

        def _on_step(self) -> bool:
            for done, info in zip(self.locals["dones"], self.locals["infos"]):
                if done:
                    self._roll_ended += 1
                    if info.get("passed"):
                        self.passed += 1
                        self._roll_passed += 1
                    else:
                        self.truncated += 1
            return True

        def _on_rollout_end(self) -> None:
            point = {"frames": int(self.num_timesteps), "passed": self._roll_passed, "ended": self._roll_ended}
            self.curve.append(point)
            log.info("frames %d: %d of %d episodes passed", point["frames"], point["passed"], point["ended"])
            self._roll_passed = self._roll_ended = 0

    class Checkpoints(BaseCallback):
        """At each rollout's start (after an update), calls ``save``; then ``on_rollout`` (progress)."""

        def __init__(self, save: Callable[[], None] | None, on_rollout: Callable[[int], None] | None) -> None:
            super().__init__()
            self.save, self.on_rollout, self.start = save, on_rollout, -1

        def _on_training_start(self) -> None:
            self.start = int(self.num_timesteps)

        def _on_rollout_start(self) -> None:
            if self.num_timesteps > self.start:  # an update has been made since this run began
                if self.save is not None:
                    self.save()
                if self.on_rollout is not None:
                    self.on_rollout(int(self.num_timesteps))

        def _on_training_end(self) -> None:
            if self.on_rollout is not None:
                self.on_rollout(int(self.num_timesteps))

        def _on_step(self) -> bool:
            return True

    return EpisodeCounter, Checkpoints


def __getattr__(name: str) -> Any:
    if name == "EpisodeCounter":  # the class, for isinstance checks and subclassing (imports SB3)
        return _callbacks()[0]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


@dataclass
class PPORun:
    """A finished training: the SB3 model, the training's figures (``result``) and what the policy saw."""

    model: Any
    result: dict[str, Any]
    settings: PPOSettings

    def export(self, path: str | Path, **meta: Any) -> Any:
        """The actor as a ``policy-v0`` ``.npz`` (:class:`~immunav.agents.policy.MlpPolicy`) with what it saw in
        training (observation, decision period, behaviour set) and ``meta``; returns the policy."""
        net = self.policy(**meta)
        net.save(path)
        return net

    def policy(self, **meta: Any) -> Any:
        from immunav.framework import parallel_env
        from immunav.framework.envs import RL_DEFAULTS

        from .mlp import MlpPolicy

        probe = parallel_env(self.settings.scenario, n_robots=1, **{**RL_DEFAULTS, **self.settings.env_kwargs()})
        try:
            enc = probe.encoder
            return MlpPolicy.from_sb3(
                self.model,
                obs_type=enc.obs_type,
                action_mask=enc.action_mask,
                normalize_obs=enc.normalize,
                action_repeat=probe.action_repeat,
                n_laser=enc.n_laser,
                n_sonar=enc.n_sonar,
                behaviour_set=probe.sim.config.behaviour_set,
                **meta,
            )
        finally:
            probe.close()


def train_ppo(
    settings: PPOSettings,
    state: Path | None = None,
    *,
    resume: bool = False,
    on_rollout: Callable[[int], None] | None = None,
    holdout_below: int = TRAIN_SEED_BASE,
) -> PPORun:
    """Train PPO by ``settings``; with ``state``, checkpoint there at every rollout boundary (and with
    ``resume``, go on from it). ``on_rollout(steps)`` is called after each update (progress)."""
    require_sb3()
    import torch
    from stable_baselines3 import PPO

    from immunav.framework.batch import git_commit
    from immunav.framework.envs import env_id, make_sb3_vec

    torch.set_num_threads(settings.threads)
    s = settings
    if s.robots > 1:  # one policy shared by the robots of each arena, through SuperSuit (.ppo_shared)
        from .ppo_shared import shared_recorder

        venv = shared_recorder(s, holdout_below)
    else:
        venv = _recorder(make_sb3_vec(env_id(s.scenario, "RL"), s.envs, **s.env_kwargs()), holdout_below)
    kind = "MultiInputPolicy" if hasattr(venv.observation_space, "spaces") else "MlpPolicy"  # obs_type="dict"
    model = PPO(kind, venv, verbose=0, seed=s.seed, device="cpu", **s.ppo)
    venv.seed(s.first_seed)  # PPO(seed=) seeds the sub-envs with `seed` itself: the arenas must stay >= 1000
    EpisodeCounter, Checkpoints = _callbacks()
    counter = EpisodeCounter()
    extra = {"wall_s": 0.0, "code": git_commit()}  # the tree trained from, read before a long run lets it change
    if resume:
        if state is None:
            raise InputError("resume needs the state file of the run to resume")
        extra = _restore(model, venv, counter, s, _read_state(state))
    t0 = time.perf_counter()

    def save() -> None:
        assert state is not None
        _write_state(
            state, _snapshot(model, venv, counter, s, {**extra, "wall_s": extra["wall_s"] + time.perf_counter() - t0})
        )

    saver = Checkpoints(save if state is not None else None, on_rollout)
    try:
        model.learn(
            total_timesteps=max(1, s.steps - model.num_timesteps),
            callback=[counter, saver],
            reset_num_timesteps=not resume,
        )
    finally:
        venv.close()
    wall = extra["wall_s"] + time.perf_counter() - t0
    return PPORun(model, _result(model, counter, venv, s, wall, extra["code"]), s)


def _result(model: Any, counter: Any, venv: Any, s: PPOSettings, wall: float, code: str | None) -> dict[str, Any]:
    from immunav.framework.envs import RL_DEFAULTS, env_id

    period = venv.decision_s
    return {
        "via": "gym" if s.robots == 1 else "supersuit",
        "scenario": s.scenario,
        "env_id": env_id(s.scenario, "RL"),
        "env_options": {k: v for k, v in {**RL_DEFAULTS, **s.env_kwargs()}.items() if k != "motion"},
        "steps": int(model.num_timesteps),
        "envs": s.envs,
        "robots_per_arena": s.robots,
        "seed": s.seed,
        "train_seeds_from": s.first_seed,
        "train_episodes_on_seeds_0_999": venv.overlap,
        "episodes_passed": counter.passed,
        "episodes_truncated": counter.truncated,
        "simulated_robot_s": round(model.num_timesteps * period, 1),
        "wall_s": round(wall, 1),
        "ppo": {"seed": s.seed, **s.ppo},
        "curve": counter.curve,
        "code": code,
        "versions": {name: md.version(name) for name in ("immunav", "stable_baselines3", "torch", "gymnasium")},
    }


def _recorder(venv: Any, holdout_below: int) -> Any:
    """``venv`` (an :class:`~immunav.framework.envs.SB3VecEnv` over the native vector env) wrapped so that it
    keeps, per sub-env, the current episode (seed and seed stream) and the actions taken since it began."""
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class Recorder(VecEnvWrapper):
        def __init__(self, inner: Any) -> None:
            super().__init__(inner)
            self.vec = inner.venv
            if not hasattr(self.vec, "replay"):
                raise InputError("PPO checkpoints need the package's own vector env (vectorization_mode None)")
            n = self.num_envs
            self.episodes: list[dict[str, Any]] = [{} for _ in range(n)]
            self.actions: list[list[int]] = [[] for _ in range(n)]
            self.overlap = 0
            first = self.vec.envs[0].parallel
            self.decision_s = first.sim.config.world.control_dt * first.action_repeat

        def rebuild(self, envs: list[dict[str, Any]], last_obs: dict[str, np.ndarray]) -> Any:
            return _rebuild_envs(self, envs, last_obs)

        def _begin(self, k: int) -> None:
            self.episodes[k] = self.vec.episode_of(k)
            self.actions[k] = []
            self.overlap += int(self.episodes[k]["seed"] < holdout_below)

        def reset(self) -> Any:
            obs = self.venv.reset()
            for k in range(self.num_envs):
                self._begin(k)
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            self._sent = [int(a) for a in np.asarray(actions).reshape(self.num_envs)]
            self.venv.step_async(actions)

        def step_wait(self) -> Any:
            obs, rew, dones, infos = self.venv.step_wait()
            for k in range(self.num_envs):
                if dones[k]:
                    self._begin(k)
                else:
                    self.actions[k].append(self._sent[k])
            return obs, rew, dones, infos

    return Recorder(venv)


# ------------------------------------------------------------------ checkpoints
def _snapshot(model: Any, venv: Any, counter: Any, s: PPOSettings, extra: dict[str, Any]) -> dict[str, Any]:
    """Everything a resumed run needs, as arrays and one JSON object (``meta``)."""
    import torch

    arrays: dict[str, np.ndarray] = {
        f"policy/{k}": v.detach().cpu().numpy() for k, v in model.policy.state_dict().items()
    }
    opt = model.policy.optimizer.state_dict()["state"]
    for idx, st in opt.items():
        for key, v in st.items():
            arrays[f"opt/{idx}/{key}"] = v.detach().cpu().numpy() if torch.is_tensor(v) else np.asarray(v)
    kind, mt, pos, has_gauss, gauss = np.random.get_state()
    arrays["rng/torch"] = torch.get_rng_state().numpy()
    arrays["rng/numpy"] = np.asarray(mt, np.uint32)
    arrays.update({f"last_obs/{k}": v for k, v in _obs_parts(model._last_obs).items()})
    py = random.getstate()
    meta = {
        "format": STATE_FORMAT,
        "settings": s.to_dict(),
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "last_episode_starts": [bool(b) for b in model._last_episode_starts],
        "numpy_rng": [kind, int(pos), int(has_gauss), float(gauss)],
        "python_rng": [py[0], list(py[1]), py[2]],
        "action_space_rng": dict(model.action_space.np_random.bit_generator.state),
        "envs": [{**venv.episodes[k], "actions": venv.actions[k]} for k in range(len(venv.episodes))],
        "overlap": venv.overlap,
        "counter": {"passed": counter.passed, "truncated": counter.truncated, "curve": counter.curve},
        "extra": extra,
    }
    return {"meta": meta, "arrays": arrays}


def _write_state(path: Path, snap: dict[str, Any]) -> None:
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(snap["meta"])), **snap["arrays"])
    with atomic_write(path, "wb", what="PPO training state") as fh:
        fh.write(buf.getvalue())


def _read_state(path: Path) -> dict[str, Any]:
    """The state file as ``{"meta": dict, "arrays": dict}``; read as data only, its size bounded first."""
    try:
        size = path.stat().st_size
        if size > MAX_STATE_BYTES:
            raise DataError(f"{str(path)!r} is {size} bytes: larger than a PPO training state ({MAX_STATE_BYTES})")
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: f[k] for k in f.files}
        meta = json.loads(str(arrays.pop("meta")))
    except DataError:
        raise
    except (OSError, ValueError, KeyError, TypeError, json.JSONDecodeError) as exc:
        raise DataError(f"{str(path)!r} is not a PPO training state: {exc}") from None
    if not isinstance(meta, dict) or meta.get("format") != STATE_FORMAT:
        raise DataError(f"{str(path)!r} is not a PPO training state (format {_describe_format(meta)})")
    return {"meta": meta, "arrays": arrays, "path": str(path)}


def _describe_format(meta: Any) -> str:
    return repr(meta.get("format"))[:60] if isinstance(meta, dict) else "missing"


def _restore(model: Any, venv: Any, counter: Any, s: PPOSettings, st: dict[str, Any]) -> dict[str, Any]:
    """Put a checkpoint back into ``model``, the sub-envs and ``counter``; every part checked first."""
    meta, arrays, where = st["meta"], st["arrays"], st["path"]
    if meta.get("settings") != json.loads(json.dumps(s.to_dict())):
        old = meta.get("settings") if isinstance(meta.get("settings"), dict) else {}
        diff = sorted(k for k in {*old, *s.to_dict()} if old.get(k) != s.to_dict().get(k))
        raise InputError(f"{where} is a training with other settings (they differ in {', '.join(diff)}); "
                         "resume it with the same ones, or remove it to start afresh")  # fmt: skip
    try:
        _restore_tensors(model, arrays)
        _restore_rngs(model, meta, arrays)
        saved = {k.removeprefix("last_obs/"): v for k, v in arrays.items() if k.startswith("last_obs/")}
        obs = venv.rebuild(meta["envs"], saved)
        n = int(meta["num_timesteps"])
        if not 0 < n < s.steps + 2 * venv.num_envs * model.n_steps:
            raise ValueError(f"num_timesteps {n} does not fit a budget of {s.steps}")
        starts = np.asarray(meta["last_episode_starts"], bool)
        if starts.shape != (venv.num_envs,):
            raise ValueError("last_episode_starts is not one flag per sub-env")
        c = meta["counter"]
        counter.passed, counter.truncated = int(c["passed"]), int(c["truncated"])
        counter.curve = [{k: int(p[k]) for k in ("frames", "passed", "ended")} for p in c["curve"][:MAX_COUNT]]
        venv.overlap = int(meta["overlap"])
        extra = {"wall_s": float(meta["extra"]["wall_s"]), "code": meta["extra"].get("code")}
    except (KeyError, TypeError, ValueError, IndexError, RuntimeError) as exc:
        raise DataError(f"{where}: cannot resume from it ({type(exc).__name__}: {exc})") from None
    model.num_timesteps, model._n_updates = n, int(meta["n_updates"])
    model._last_obs, model._last_episode_starts = obs, starts
    return extra


def _restore_tensors(model: Any, arrays: dict[str, np.ndarray]) -> None:
    import torch

    policy = model.policy
    fresh = policy.state_dict()
    saved = {k.removeprefix("policy/"): v for k, v in arrays.items() if k.startswith("policy/")}
    if set(saved) != set(fresh):
        raise ValueError(f"the policy's tensors are {sorted(saved)[:6]}..., this model's {sorted(fresh)[:6]}...")
    for k, v in saved.items():
        if v.shape != tuple(fresh[k].shape) or v.dtype != fresh[k].detach().numpy().dtype:
            raise ValueError(f"tensor {k} is {v.dtype}{v.shape}, this model's {tuple(fresh[k].shape)}")
    policy.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in saved.items()})
    opt = policy.optimizer.state_dict()
    n_params = sum(len(g["params"]) for g in opt["param_groups"])
    state: dict[int, dict[str, Any]] = {}
    for key, v in arrays.items():
        if key.startswith("opt/"):
            _, idx, name = key.split("/", 2)
            i = int(idx)
            if not 0 <= i < n_params or name not in ("step", "exp_avg", "exp_avg_sq"):
                raise ValueError(f"optimiser entry {key!r} is not one of Adam's")
            state.setdefault(i, {})[name] = torch.from_numpy(np.array(v))
    shapes = [tuple(p.shape) for g in policy.optimizer.param_groups for p in g["params"]]
    for i, st in state.items():
        if set(st) != {"step", "exp_avg", "exp_avg_sq"} or any(
            tuple(st[m].shape) != shapes[i] for m in ("exp_avg", "exp_avg_sq")
        ):
            raise ValueError(f"optimiser state {i} does not fit parameter {i} ({shapes[i]})")
    policy.optimizer.load_state_dict({"state": state, "param_groups": opt["param_groups"]})


def _restore_rngs(model: Any, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
    import torch

    t = arrays["rng/torch"]
    if t.dtype != np.uint8 or t.shape != tuple(torch.get_rng_state().shape):
        raise ValueError("torch's random state has the wrong size")
    mt = arrays["rng/numpy"]
    kind, pos, has_gauss, gauss = meta["numpy_rng"]
    if kind != "MT19937" or mt.shape != (624,) or mt.dtype != np.uint32 or not 0 <= int(pos) <= 624:
        raise ValueError("NumPy's random state is not an MT19937 state")
    version, words, py_gauss = meta["python_rng"]
    if len(words) != 625 or not all(isinstance(w, int) and 0 <= w < 2**32 for w in words):
        raise ValueError("Python's random state is not a Mersenne Twister state")
    space_rng = np.random.default_rng()
    space_rng.bit_generator.state = meta["action_space_rng"]  # a malformed one raises ValueError/TypeError/KeyError
    torch.set_rng_state(torch.from_numpy(np.array(t)))
    np.random.set_state((kind, mt, int(pos), int(has_gauss), float(gauss)))
    random.setstate((int(version), tuple(words), None if py_gauss is None else float(py_gauss)))
    model.action_space.np_random.bit_generator.state = meta["action_space_rng"]


def _rebuild_envs(venv: Any, envs: list[dict[str, Any]], last_obs: dict[str, np.ndarray]) -> Any:
    """Each sub-env replayed to where the checkpoint left it; its observation must be the one saved."""
    if not isinstance(envs, list) or len(envs) != venv.num_envs:
        raise ValueError(
            f"the state has {len(envs) if isinstance(envs, list) else 'no'} sub-envs, the run {venv.num_envs}"
        )
    n_actions = int(venv.action_space.n)
    obs = []
    for k, e in enumerate(envs):
        seed, acts = e["seed"], e["actions"]
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
            raise ValueError(f"sub-env {k}: seed {seed!r} is not a seed")
        if not isinstance(acts, list) or len(acts) > MAX_REPLAY:
            raise ValueError(f"sub-env {k}: its actions are not a list of at most {MAX_REPLAY}")
        if not all(isinstance(a, int) and not isinstance(a, bool) and 0 <= a < n_actions for a in acts):
            raise ValueError(f"sub-env {k}: an action is not a behaviour 0..{n_actions - 1}")
        obs.append(venv.vec.replay(k, seed, e["stream"], acts))
        venv.episodes[k] = {"seed": seed, "stream": e["stream"]}
        venv.actions[k] = list(acts)
    out = venv.vec._batch_obs(obs)
    rebuilt = _obs_parts(out)
    if set(rebuilt) != set(last_obs) or not all(np.array_equal(rebuilt[k], last_obs[k]) for k in rebuilt):
        raise ValueError("the rebuilt sub-envs do not reach the saved observations (another immunav version?)")
    return out
