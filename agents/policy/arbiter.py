"""``policy-v0``: a trained policy (or any callable ``observation -> behaviour``) playing as an arbiter.

The arbiter hands the policy the observation the envs would give (:class:`~immunav.framework.ObservationEncoder`:
the same laser, sonar, antigens, door and contact values, the same action mask), so a policy trained on
``parallel_env``/``gymnasium.make("immunav/...")`` decides in ``immunav run``, ``immunav bench`` and
``benchmarks/compare.py`` exactly as it did in training, beside the other arbiters on the same seeds.

Options:

- ``model``: empty or ``one-door``: the shipped PPO policy (``ppo_one_door.npz``, trained by ``immunav train
  --method ppo`` in ``one-door-v0``; its budget and provenance are in the file's ``meta`` and in docs/envs.md);
  ``random-room``: the shipped PPO policy trained the same way in the ``random-room-v0`` family
  (``ppo_random_room.npz``; docs/training.md); ``one-door-4robots``: one policy shared by the 4 robots of
  ``one-door-v0`` arenas in training (``--method-opt robots=4``; ``ppo_one_door_4robots.npz``); a ``.npz``
  exported by
  :meth:`~.mlp.MlpPolicy.save`; or a ``.zip`` saved by Stable-Baselines3 (PPO or A2C; needs ``immunav[rl]``),
  whose actor's weights are read into numpy at load without unpickling anything (:mod:`.sb3_zip`; see
  docs/security.md).
- ``algo``: the SB3 class of a ``.zip`` (default ``PPO``).
- ``policy``: instead of a model, ``"module:attr"``, a callable taking the observation and returning a behaviour
  index. This imports and runs code, as an entry point does: give it only on the command line or in code
  (``bench --replay`` refuses a stored row that names one; docs/security.md); ``obs_type`` and ``action_mask`` say which observation it takes (a model's file says it itself).
- ``normalize_obs``: whether the policy takes normalised observations (the envs' ``normalize_obs``), for a
  callable or an SB3 ``.zip``, which does not record it (an exported ``.npz`` does, and its record wins).
- ``deterministic``: the most probable behaviour (default); false: sample from the policy's distribution with
  the arbiter's seeded generator (so one seed still gives one episode).

The behaviour chosen goes through the same pre-emption rule as in the env: a choice that the mask forbids is
ignored there and here alike.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from immunav.framework import (
    N_BEHAVIOURS,
    Arbiter,
    ArbiterContext,
    ConfigError,
    Observation,
    ObservationEncoder,
    PluginFailure,
)

from .mlp import MlpPolicy, PolicyFileError

__all__ = ["PolicyArbiter", "PolicyConfig", "SHIPPED_MODEL", "SHIPPED_MODELS", "load_policy"]

SHIPPED_MODEL = Path(__file__).with_name("ppo_one_door.npz")
SHIPPED_MODELS = {  # model=NAME: the models shipped with the package (a file needs .npz or .zip, so no clash)
    "one-door": SHIPPED_MODEL,
    "random-room": Path(__file__).with_name("ppo_random_room.npz"),
    "one-door-4robots": Path(__file__).with_name("ppo_one_door_4robots.npz"),
}


@dataclass(frozen=True)
class PolicyConfig:
    model: str = ""
    algo: str = "PPO"
    policy: str = ""
    obs_type: Literal["flat", "dict"] = "flat"
    action_mask: bool = True
    normalize_obs: bool = False
    deterministic: bool = True

    def __post_init__(self) -> None:
        if self.model and self.policy:
            raise ValueError(
                f"give a model or a policy callable, not both (model={self.model!r}, policy={self.policy!r})"
            )
        if self.policy and ":" not in self.policy:
            raise ValueError(f"policy must be 'module:attr', got {self.policy!r}")


def load_policy(path: str | Path, algo: str = "PPO") -> MlpPolicy:
    """An :class:`MlpPolicy` from a ``.npz`` file or a Stable-Baselines3 ``.zip``."""
    path = Path(path)
    try:
        is_file = path.is_file()
    except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL byte
        raise PolicyFileError(
            f"cannot read policy file {str(path)[:200]!r}: {getattr(exc, 'strerror', None) or exc}"
        ) from None
    if not is_file:
        raise PolicyFileError(
            f"no policy file {str(path)[:200]!r} (a model is a .npz or .zip file, or a shipped one: "
            f"{', '.join(SHIPPED_MODELS)})"
        )
    if path.suffix == ".npz":
        return MlpPolicy.load(path)
    if path.suffix != ".zip":
        raise PolicyFileError(f"a policy file is a .npz (exported) or a .zip (Stable-Baselines3), got {path.name!r}")
    from .sb3_zip import load_sb3_zip  # reads the weights and spaces as data: nothing in the file is unpickled

    return load_sb3_zip(path, algo)


class PolicyArbiter(Arbiter):
    """A trained policy (default: the shipped PPO) choosing behaviours from the env's observation."""

    Config = PolicyConfig
    description = "a trained policy (the shipped PPO by default) choosing behaviours from the envs' observation"
    version = 0
    code_options = ("policy",)

    def __init__(self, config: PolicyConfig | None = None, policy: MlpPolicy | Callable[[Any], int] | None = None):
        super().__init__(config)
        cfg: PolicyConfig = self.config
        self.net: MlpPolicy | None = None
        self.fn: Callable[[Any], int] | None = None
        try:
            if policy is None and cfg.policy:
                mod, _, attr = cfg.policy.partition(":")
                policy = getattr(importlib.import_module(mod), attr)
            if policy is None:
                policy = load_policy(SHIPPED_MODELS.get(cfg.model, cfg.model) or SHIPPED_MODEL, cfg.algo)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"policy-v0: cannot load policy {cfg.policy!r}: {exc}") from None
        except PolicyFileError as exc:
            raise ConfigError(f"policy-v0: {exc}") from None
        if isinstance(policy, MlpPolicy):
            if policy.n_actions != N_BEHAVIOURS:
                raise ConfigError(
                    f"policy-v0: the policy has {policy.n_actions} actions, not the {N_BEHAVIOURS} behaviours"
                )
            self.net = policy
            obs_type, mask = policy.meta.get("obs_type", "flat"), bool(policy.meta.get("action_mask", False))
        elif callable(policy):
            self.fn = policy
            obs_type, mask = cfg.obs_type, cfg.action_mask
        else:
            raise ConfigError(f"policy-v0: {policy!r} is neither a policy network nor a callable")
        self.obs_type, self.mask = str(obs_type), mask
        meta = self.net.meta if self.net is not None else {}
        self.normalize = bool(meta.get("normalize_obs", cfg.normalize_obs))  # the env's normalize_obs in training
        repeat = meta.get("action_repeat", 1)  # control periods per decision in training
        if isinstance(repeat, bool) or not isinstance(repeat, int) or not 1 <= repeat <= 1000:
            raise ConfigError(f"policy-v0: the policy's action_repeat must be a whole number 1..1000, got {repeat!r}")
        self.repeat = repeat
        self._held: tuple[int, int] = (0, -1)  # (periods since the last decision, that decision)
        self._encoder: ObservationEncoder | None = None
        self._last: dict[str, Any] = {}

    def setup(self, context: ArbiterContext) -> None:
        super().setup(context)
        trained = self.net.meta.get("behaviour_set") if self.net is not None else None
        if trained is not None and trained != context.behaviour_set:
            raise ConfigError(
                f"policy-v0: the policy was trained with the {trained!r} behaviour set, this simulation uses "
                f"{context.behaviour_set!r}"
            )

    def _encode(self, obs: Observation) -> Any:
        n_laser, n_sonar = len(obs.readings.laser), len(obs.readings.sonar)
        enc = self._encoder
        if enc is None or (enc.n_laser, enc.n_sonar) != (n_laser, n_sonar):
            meta = self.net.meta if self.net is not None else {}
            want = (meta.get("n_laser", n_laser), meta.get("n_sonar", n_sonar))
            if want != (n_laser, n_sonar):
                raise ConfigError(
                    f"policy-v0: the policy was trained with {want[0]} laser beams and {want[1]} sonar "
                    f"transducers; this simulation has {n_laser} and {n_sonar}"
                )
            enc = self._encoder = ObservationEncoder(
                n_laser, n_sonar, obs_type=self.obs_type, action_mask=self.mask, normalize=self.normalize
            )
        return enc.encode(obs)

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self._held = (0, -1)

    def decide(self, obs: Observation) -> int:
        """The policy's choice; a policy trained with ``action_repeat`` k decides every k control periods and
        holds its choice in between, as the env repeated it."""
        since, held = self._held
        if held >= 0 and since < self.repeat:
            self._held = (since + 1, held)
            return held
        choice = self._choose(obs)
        self._held = (1, choice)
        return choice

    def _choose(self, obs: Observation) -> int:
        x = self._encode(obs)
        if self.fn is not None:
            raw = self.fn(x)
            if isinstance(raw, (bool, np.bool_)) or not isinstance(raw, (int, np.integer)):  # 3.7 is not 3
                raise PluginFailure(
                    f"policy-v0: the policy {self.config.policy or 'callable'} returned {raw!r:.60}, "
                    f"not a whole behaviour index"
                )
            choice = int(raw)
            self._last = {"policy_choice": choice}
            return choice
        assert self.net is not None
        z = self.net.logits(x).astype(np.float64)
        if self.config.deterministic:
            choice = int(np.argmax(z))
        else:
            p = np.exp(z - z.max())
            choice = int(self.rng.choice(len(p), p=p / p.sum()))
        self._last = {"policy_choice": choice, "logit_margin": round(float(np.sort(z)[-1] - np.sort(z)[-2]), 4)}
        return choice

    def trace(self) -> dict[str, Any]:
        return dict(self._last)
