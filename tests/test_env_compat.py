"""No silent breaks: every name the docs show imports; the removed paths and ids still work, warning once; the
framework imports without the heavy libraries and still registers its ids; a policy trained with
``action_repeat`` and normalised observations plays as ``policy-v0`` exactly as in the env."""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "docs" / "envs.md", ROOT / "CHANGELOG.md"]
_IMPORT = re.compile(r"^\s*(from\s+(immunav[\w.]*)\s+import\s+([\w, ]+)|import\s+(immunav[\w.]*))", re.M)
_DOTTED = re.compile(r"`(immunav\.(?:framework|agents|scenarios)\b[\w.]*)")


def _shown_names() -> list[tuple[str, str | None]]:
    """(module, name) of every ``from immunav... import name`` / ``import immunav...`` and backticked
    ``immunav.x.y`` in the docs (but what a changelog lists as removed)."""
    found: set[tuple[str, str | None]] = set()
    for doc in DOCS:
        text = re.sub(r"### Removed.*?(?=\n##|\Z)", "", doc.read_text(encoding="utf-8"), flags=re.S)  # gone on purpose
        for m in _IMPORT.finditer(text):
            if m.group(2):
                found.update((m.group(2), n.strip()) for n in m.group(3).split(",") if n.strip())
            else:
                found.add((m.group(4), None))
        for dotted in _DOTTED.findall(text):
            found.add((dotted.rstrip("."), None))
    return sorted(found, key=lambda t: (t[0], t[1] or ""))


def _resolve(dotted: str) -> object:
    """A module, or an attribute of the longest importable prefix."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj: object = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


@pytest.mark.parametrize("module,name", _shown_names(), ids=lambda v: str(v))
def test_every_name_the_docs_show_imports(module, name):
    if module.endswith(".sb3") or name in ("SB3VecEnv", "make_sb3_vec"):
        pytest.importorskip("stable_baselines3")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # the docs show the deprecated aliases too
        obj = _resolve(module)
        if name is not None:
            assert getattr(obj, name) is not None


def _fresh(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_loads_no_heavy_library_and_the_ids_appear_when_gymnasium_or_pettingzoo_is_imported():
    got = _fresh(
        """
        import json, sys
        import immunav.framework
        heavy = [m for m in ("numba", "networkx", "gymnasium", "pettingzoo", "pybullet") if m in sys.modules]
        import pettingzoo, gymnasium
        print(json.dumps({"heavy": heavy, "gym": "immunav/OneDoorRL-v0" in gymnasium.registry,
                          "pz": "immunav/OneDoorFlat-v0" in pettingzoo.parallel_registry}))
        """
    )
    assert got == {"heavy": [], "gym": True, "pz": True}


def test_removed_paths_and_ids_work_and_warn_once():
    got = _fresh(
        """
        import json, warnings
        warnings.simplefilter("always")
        with warnings.catch_warnings(record=True) as w:
            from immunav.framework import pz_env
            import immunav.framework.pz_env as again
            from immunav.framework.gym_wrapper import register_envs
            register_envs(); register_envs()
            import gymnasium
            e1 = gymnasium.make("immunav/Scenario-v0", scenario="one-door-v0", motion="kinematic")
            e2 = gymnasium.make("immunav/Scenario-v0", scenario="cluttered-v0", motion="kinematic")
            obs, _ = e1.reset(seed=0)
        msgs = [str(x.message) for x in w if issubclass(x.category, DeprecationWarning)]
        print(json.dumps({"msgs": msgs, "same": pz_env.parallel_env is again.parallel_env,
                          "scen": e2.unwrapped.parallel.scenario.__class__.__name__}))
        """
    )
    kinds = ["immunav.framework.pz_env", "immunav.framework.gym_wrapper", "register_envs()", "immunav/Scenario-v0"]
    for kind in kinds:
        assert sum(kind in m for m in got["msgs"]) == 1, (kind, got["msgs"])
    assert got["same"] and got["scen"] == "Cluttered"


def test_a_policy_with_action_repeat_and_normalised_observations_plays_as_in_the_env():
    from immunav.agents.policy import MlpPolicy, PolicyArbiter
    from immunav.framework import SimConfig, WorldConfig, gym_env, run_episode, scenarios

    rng = np.random.default_rng(1003)
    w = [(rng.normal(size=(16, 202)).astype(np.float32), np.zeros(16, np.float32))]
    w.append((rng.normal(size=(12, 16)).astype(np.float32), rng.normal(size=12).astype(np.float32)))
    meta = {"obs_type": "flat", "action_mask": False, "normalize_obs": True, "action_repeat": 5}
    net = MlpPolicy(w, meta)
    env = gym_env(action_mask=False, normalize_obs=True, action_repeat=5, motion="kinematic", max_episode_s=30.0)
    obs, _ = env.reset(seed=1004)
    chosen = []
    while True:
        a = int(np.argmax(net.logits(obs)))
        chosen.extend([a] * 5)
        obs, _, term, trunc, _info = env.step(a)
        if term or trunc:
            break
    pose_env = env.unwrapped.parallel.sim.world.robots[0].pose.copy()
    env.close()
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=30.0)
    res = run_episode(scenarios().create("one-door-v0"), PolicyArbiter(policy=net), 1004, cfg, record=True)
    assert res.trajectory is not None
    played = [b[0] for b in res.behaviours]
    assert played == chosen[: len(played)]
    assert np.allclose(res.trajectory[-1, 0], pose_env)


def test_a_first_compile_is_announced_once_and_leaves_numbas_own_dispatcher(monkeypatch, caplog):
    import logging

    from immunav.framework.sim import kernels as compiled
    from immunav.framework.sim import lazy_kernels

    monkeypatch.setattr(lazy_kernels, "_cached", lambda d: False)  # as on a new install
    monkeypatch.setattr(lazy_kernels._Kernels, "_announced", False)
    k = lazy_kernels._Kernels()
    with caplog.at_level(logging.INFO, logger=lazy_kernels.__name__):
        a = np.arange(3.0)
        assert k.mean_abs_diff(a, a + 1.0) == 1.0
        assert k.mean_abs_diff(a, a) == 0.0
        assert k.door_candidates is not compiled.door_candidates  # still to be called once: announced then
    warned = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warned) == 1 and "compiling the simulation's kernels" in warned[0].getMessage()
    assert k.mean_abs_diff is compiled.mean_abs_diff  # after its first call: the dispatcher itself
