"""A Stable-Baselines3 ``.zip`` read as data: the actor's weights and the spaces, never its pickled parts.

SB3's ``load`` unpickles (cloudpickle) the classes and spaces stored in the zip's ``data`` entry, so a crafted
file runs code when loaded. This reader does not call it: it takes

- the weights from ``policy.pth`` with ``torch.load(weights_only=True)`` (tensors only: a pickled object in it is
  refused by torch),
- the observation and action spaces from the readable text SB3 writes beside each pickled value in ``data``
  (``":type:"``, ``"spaces"``, ``"_shape"``, ``"n"``),
- the network's shape from the weights' names and shapes (``mlp_extractor.policy_net.<i>``, ``action_net``)
  and its activation from ``policy_kwargs`` (SB3's default ``Tanh`` when it names none).

When SB3 pickled ``policy_kwargs`` (they hold a class: ``activation_fn``, ``optimizer_class``), the pickle is
parsed with :mod:`pickletools` (opcodes listed, nothing run) for the activation's name; an activation other than
torch's ``Tanh``/``ReLU`` or a custom feature extractor is refused: export such a policy with
:meth:`~.mlp.MlpPolicy.from_sb3` and :meth:`~.mlp.MlpPolicy.save` where the file is trusted. Every entry's
size is checked before it is read (no zip bomb).
"""

from __future__ import annotations

import base64
import io
import json
import pickletools
import re
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from .mlp import MlpPolicy, PolicyFileError

__all__ = ["load_sb3_zip", "SB3_ALGORITHMS", "MAX_ZIP_ENTRY_BYTES"]

SB3_ALGORITHMS = ("PPO", "A2C")  # actor-critic models whose actor is an MLP with a linear action head
MAX_ZIP_ENTRY_BYTES = 256 * 1024 * 1024
_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu"}
_SPACE_PART = re.compile(r"'([A-Za-z0-9_]+)':\s*([A-Za-z]+)\(")


def _entry(z: zipfile.ZipFile, name: str, source: str) -> bytes:
    try:
        info = z.getinfo(name)
    except KeyError:
        raise PolicyFileError(f"{source!r} is not a Stable-Baselines3 model: it has no {name!r} entry") from None
    if info.file_size > MAX_ZIP_ENTRY_BYTES:
        raise PolicyFileError(f"{source!r}: its {name!r} entry is larger than {MAX_ZIP_ENTRY_BYTES >> 20} MiB")
    with z.open(info) as fh:
        data = fh.read(MAX_ZIP_ENTRY_BYTES + 1)
    if len(data) > MAX_ZIP_ENTRY_BYTES:
        raise PolicyFileError(f"{source!r}: its {name!r} entry is larger than {MAX_ZIP_ENTRY_BYTES >> 20} MiB")
    return data


def _type_name(value: Any) -> str:
    text = value.get(":type:", "") if isinstance(value, dict) else ""
    return text.rsplit(".", 1)[-1].rstrip("'>") if isinstance(text, str) else ""


def _keys(space: Any, source: str) -> list[str]:
    """The observation's parts (a ``Dict`` space, in SB3's sorted order) or ``[]`` for a ``Box``."""
    kind = _type_name(space)
    if kind == "Box":
        return []
    if kind != "Dict" or not isinstance(space.get("spaces"), str):
        raise PolicyFileError(f"{source!r}: unsupported observation space {kind or 'unknown'!r} (Box or Dict)")
    parts = _SPACE_PART.findall(space["spaces"])
    bad = [f"{k} ({t})" for k, t in parts if t not in ("Box", "MultiBinary")]
    if not parts or bad:
        raise PolicyFileError(f"{source!r}: observation parts must be Box/MultiBinary, got {', '.join(bad) or '?'}")
    return [k for k, _ in parts]


def _pickled_strings(text: str, source: str) -> list[str]:
    """The strings in a pickle (names of classes and keys), read by :mod:`pickletools` opcode by opcode: the
    pickle is parsed, never run."""
    try:
        raw = base64.b64decode(text, validate=True)
        return [a for _op, a, _pos in pickletools.genops(raw) if isinstance(a, str)]
    except Exception as exc:  # not base64, a truncated or malformed pickle
        raise PolicyFileError(f"{source!r}: its policy_kwargs cannot be read ({type(exc).__name__})") from None


def _pickled_activation(kwargs: dict[str, Any], source: str) -> str | None:
    """The activation named in pickled ``policy_kwargs`` (SB3 pickles them when they hold a class), or None."""
    text = kwargs.get(":serialized:")
    strings = _pickled_strings(text if isinstance(text, str) else "", source)
    if "features_extractor_class" in strings:
        raise PolicyFileError(f"{source!r}: a custom feature extractor is not supported (SB3's flatten only)")
    if "activation_fn" not in strings:
        return None
    i = strings.index("activation_fn")
    if strings[i + 1 : i + 2] != ["torch.nn.modules.activation"] or len(strings) < i + 3:
        raise PolicyFileError(f"{source!r}: its activation is not one of torch.nn's (Tanh, ReLU)")
    return f"<class 'torch.nn.modules.activation.{strings[i + 2]}'>"


def _activation(data: dict[str, Any], source: str) -> str:
    kwargs = data.get("policy_kwargs", {})
    if not isinstance(kwargs, dict):
        raise PolicyFileError(f"{source!r}: its policy_kwargs are not a mapping")
    act = _pickled_activation(kwargs, source) if ":serialized:" in kwargs else kwargs.get("activation_fn")
    if act is None:
        return "tanh"  # SB3's ActorCriticPolicy default
    name = _type_name(act) if isinstance(act, dict) else str(act).rsplit(".", 1)[-1].rstrip("'>")
    if name not in _ACTIVATIONS:
        raise PolicyFileError(f"{source!r}: unsupported activation {name!r}; supported: Tanh, ReLU")
    return _ACTIVATIONS[name]


def _layers(weights: dict[str, Any], source: str) -> list[tuple[np.ndarray, np.ndarray]]:
    if any(k.startswith("features_extractor.") or k.startswith("pi_features_extractor.") for k in weights):
        raise PolicyFileError(f"{source!r}: a learnt feature extractor is not supported (SB3's flatten only)")
    hidden = sorted(
        int(m.group(1)) for k in weights if (m := re.fullmatch(r"mlp_extractor\.policy_net\.(\d+)\.weight", k))
    )
    names = [f"mlp_extractor.policy_net.{i}" for i in hidden] + ["action_net"]
    out = []
    for n in names:
        w, b = weights.get(f"{n}.weight"), weights.get(f"{n}.bias")
        if w is None or b is None or getattr(w, "ndim", 0) != 2 or getattr(b, "ndim", 0) != 1:
            raise PolicyFileError(f"{source!r}: the policy's weights lack a 2-D {n}.weight and 1-D {n}.bias")
        out.append((w.detach().cpu().numpy(), b.detach().cpu().numpy()))
    return out


def load_sb3_zip(path: str | Path, algo: str = "PPO") -> MlpPolicy:
    """The actor of the SB3 model in ``path`` (PPO or A2C) as an :class:`MlpPolicy`, without unpickling."""
    source = Path(path).name
    if algo not in SB3_ALGORITHMS:
        raise PolicyFileError(f"unknown Stable-Baselines3 algorithm {algo!r}; supported: {', '.join(SB3_ALGORITHMS)}")
    try:
        import torch
    except ImportError:
        raise PolicyFileError(f"{source!r} is a Stable-Baselines3 model: pip install 'immunav[rl]'") from None
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(_entry(z, "data", source).decode("utf-8"))
            pth = _entry(z, "policy.pth", source)
        with warnings.catch_warnings():  # torch warns of a pickle protocol it then refuses anyway
            warnings.simplefilter("ignore")
            weights = torch.load(io.BytesIO(pth), map_location="cpu", weights_only=True)
    except PolicyFileError:
        raise
    except Exception as exc:  # a bad zip, bad JSON, a pickle torch refuses (weights_only), a truncated file
        raise PolicyFileError(f"{source!r} is not a readable Stable-Baselines3 model ({type(exc).__name__})") from None
    if not isinstance(data, dict) or not isinstance(weights, dict):
        raise PolicyFileError(f"{source!r} is not a Stable-Baselines3 model (its data or weights are not a mapping)")
    action: dict[str, Any] = data.get("action_space") or {}
    if not isinstance(action, dict) or _type_name(action) != "Discrete":
        raise PolicyFileError(f"{source!r}: the policy's actions must be Discrete behaviours")
    keys = _keys(data.get("observation_space"), source)
    layers = _layers(weights, source)
    if str(action.get("n")) != str(layers[-1][0].shape[0]):
        raise PolicyFileError(
            f"{source!r}: {action.get('n')} actions, but the action head has {layers[-1][0].shape[0]}"
        )
    meta: dict[str, Any] = {"activation": _activation(data, source), "keys": keys, "source": source}
    meta["action_mask"] = "action_mask" in keys
    meta["obs_type"] = "flat" if not keys or keys == ["action_mask", "observation"] else "dict"
    return MlpPolicy(layers, meta)
