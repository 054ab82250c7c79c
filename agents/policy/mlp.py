"""A trained actor network in plain numpy: what ``policy-v0`` runs, loaded from a ``.npz`` file or taken out of a
saved Stable-Baselines3 model.

An exported policy plays without torch or SB3 installed (so worker processes stay light), and its decisions are
SB3's own: :meth:`MlpPolicy.from_sb3` copies the weights of an ``ActorCriticPolicy`` (PPO, A2C) with a
``Discrete`` action space and a flatten or combined (dict) features extractor; the forward pass is the same
layers with the same activations (checked against ``model.predict`` in the tests).

File format (``.npz``): arrays ``w0, b0, w1, b1, …`` (the last pair gives the logits) and ``meta``, a JSON
string: ``format`` (``"immunav-mlp-policy/1"``), ``activation`` (``tanh`` or ``relu``), ``keys`` (for a dict
observation, the keys whose flattened values are concatenated, in order; empty for a flat one), ``obs_type``,
``action_mask``, ``n_laser``, ``n_sonar``, ``behaviour_set`` and whatever the exporter adds (the training's
provenance).
"""

from __future__ import annotations

import itertools
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from immunav.framework import DataError

__all__ = ["MlpPolicy", "PolicyFileError", "FORMAT"]

FORMAT = "immunav-mlp-policy/1"
MAX_NPZ_BYTES = 256 * 1024 * 1024  # unpacked arrays of a policy file (the shipped one: ~100 kB)
_ACTIVATIONS: dict[str, Callable[[np.ndarray], np.ndarray]] = {"tanh": np.tanh, "relu": lambda x: np.maximum(x, 0.0)}


class PolicyFileError(DataError, ValueError):
    """A policy file that cannot be read, or a model that cannot be exported."""


class MlpPolicy:
    """Logits of the behaviours from an observation as the envs give it (:mod:`immunav.framework.envs.spaces`)."""

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], meta: dict[str, Any]) -> None:
        if not weights:
            raise PolicyFileError("a policy needs at least one layer")
        act = meta.get("activation", "tanh")
        if act not in _ACTIVATIONS:
            raise PolicyFileError(f"unknown activation {act!r}; known: {', '.join(_ACTIVATIONS)}")
        for k, ((w, b), (w2, _b2)) in enumerate(itertools.pairwise(weights)):
            if w.shape[0] != b.shape[0] or w2.shape[1] != w.shape[0]:
                raise PolicyFileError(f"layer {k} of shape {w.shape} does not feed layer {k + 1} of shape {w2.shape}")
        self.weights = [(np.asarray(w, np.float32), np.asarray(b, np.float32)) for w, b in weights]
        self.meta = dict(meta)
        self._act = _ACTIVATIONS[act]
        self.keys: list[str] = list(meta.get("keys", []))

    @property
    def n_inputs(self) -> int:
        return int(self.weights[0][0].shape[1])

    @property
    def n_actions(self) -> int:
        return int(self.weights[-1][0].shape[0])

    def features(self, obs: Any) -> np.ndarray:
        """The network's input: the observation flattened as SB3's extractors do."""
        if self.keys:
            parts = [np.asarray(obs[k], np.float32).ravel() for k in self.keys]
            return np.concatenate(parts)
        return np.asarray(obs, np.float32).ravel()

    def logits(self, obs: Any) -> np.ndarray:
        x = self.features(obs)
        if x.shape != (self.n_inputs,):
            raise ValueError(f"the policy takes {self.n_inputs} inputs, the observation has {x.size}")
        for w, b in self.weights[:-1]:
            x = self._act(w @ x + b)
        w, b = self.weights[-1]
        return w @ x + b

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        arrays: dict[str, Any] = {
            f"{kind}{k}": a for k, (w, b) in enumerate(self.weights) for kind, a in (("w", w), ("b", b))
        }
        np.savez_compressed(path, meta=np.array(json.dumps({**self.meta, "format": FORMAT})), **arrays)

    @classmethod
    def load(cls, path: str | Path) -> MlpPolicy:
        """The policy in an exported ``.npz`` (``allow_pickle=False``; its arrays' unpacked sizes checked first)."""
        try:
            with zipfile.ZipFile(path) as z:
                unpacked = sum(i.file_size for i in z.infolist())
            if unpacked > MAX_NPZ_BYTES:
                raise PolicyFileError(
                    f"policy file {str(path)!r} unpacks to {unpacked:,} bytes; at most {MAX_NPZ_BYTES:,}"
                )
            with np.load(path, allow_pickle=False) as f:
                meta = json.loads(str(f["meta"]))
                n = sum(1 for k in f.files if k.startswith("w"))
                weights = [(f[f"w{k}"], f[f"b{k}"]) for k in range(n)]
        except PolicyFileError:
            raise
        except (OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, RecursionError) as exc:
            raise PolicyFileError(f"cannot read policy file {str(path)!r}: {type(exc).__name__}: {exc}") from None
        if not isinstance(meta, dict):
            raise PolicyFileError(f"{str(path)!r} is not an immunav policy file (its meta is not an object)")
        if meta.get("format") != FORMAT:
            raise PolicyFileError(f"{str(path)!r} is not an immunav policy file (format {meta.get('format')!r})")
        return cls(weights, meta)

    @classmethod
    def from_sb3(cls, model: Any, **meta: Any) -> MlpPolicy:
        """The actor of a Stable-Baselines3 ``ActorCriticPolicy`` model (PPO, A2C) as numpy layers."""
        import torch.nn as nn
        from gymnasium import spaces

        policy = getattr(model, "policy", model)
        net, head = (
            getattr(getattr(policy, "mlp_extractor", None), "policy_net", None),
            getattr(policy, "action_net", None),
        )
        if net is None or not isinstance(head, nn.Linear):
            raise PolicyFileError(f"{type(policy).__name__} is not an actor-critic policy with a linear action head")
        weights, activation = [], None
        for m in [*net, head]:
            if isinstance(m, nn.Linear):
                weights.append((m.weight.detach().cpu().numpy(), m.bias.detach().cpu().numpy()))
            elif isinstance(m, (nn.Tanh, nn.ReLU)):
                name = "tanh" if isinstance(m, nn.Tanh) else "relu"
                if activation not in (None, name):
                    raise PolicyFileError("the policy mixes activations; only one kind is supported")
                activation = name
            else:
                raise PolicyFileError(f"unsupported layer {type(m).__name__} in the policy network")
        space = policy.observation_space
        keys: list[str] = []
        if isinstance(space, spaces.Dict):
            for k, sub in space.spaces.items():
                if not isinstance(sub, (spaces.Box, spaces.MultiBinary)):
                    raise PolicyFileError(f"observation part {k!r} is a {type(sub).__name__}: only Box/MultiBinary")
                keys.append(k)
        elif not isinstance(space, spaces.Box):
            raise PolicyFileError(f"unsupported observation space {space}")
        if not isinstance(policy.action_space, spaces.Discrete):
            raise PolicyFileError(f"the policy's actions must be Discrete behaviours, got {policy.action_space}")
        return cls(weights, {"activation": activation or "tanh", "keys": keys, **meta})
