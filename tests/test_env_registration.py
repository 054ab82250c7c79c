"""Every scenario has a Gymnasium and a PettingZoo id, made with the libraries' own ``make`` in a fresh interpreter,
registered lazily (no scenario imported before an env is made), a third-party scenario included."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from importlib import metadata as md
from pathlib import Path

import gymnasium
import pettingzoo
import pytest

import immunav.framework.envs.registration as reg
from immunav.framework import Scenario, cli, scenarios
from immunav.framework.plugins.registry import Registry

IDS = reg.env_ids()


def _python(code: str, **env: str) -> dict:
    """Run ``code`` in a fresh interpreter; it prints one JSON object last."""
    import os

    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, **env},
        cwd=Path(__file__).resolve().parent,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def fresh() -> dict:
    """``gymnasium.make("immunav.framework:<id>")`` for every id, in an interpreter that imported nothing else."""
    return _python(
        """
        import json, sys
        import gymnasium
        out = {}
        first = gymnasium.make("immunav.framework:immunav/OneDoor-v0", motion="kinematic")
        # the module prefix imported the framework, which registered every id, and the one scenario made
        out["scenario_modules"] = sorted(m for m in sys.modules if m.startswith("immunav.scenarios."))
        out["ids"] = sorted(k for k in gymnasium.registry if k.startswith("immunav/"))
        first.close()
        for gid in IDS:
            env = gymnasium.make("immunav.framework:" + gid, motion="kinematic")
            obs, info = env.reset(seed=0)
            ok = env.observation_space.contains(obs)
            for _ in range(5):
                obs, r, term, trunc, info = env.step(env.action_space.sample(obs["action_mask"]))
                ok = ok and env.observation_space.contains(obs)
            out[gid] = {"ok": ok, "steps": env.spec.max_episode_steps, "scenario": env.spec.kwargs["scenario"],
                        "time": info["time"], "wrappers": str(env)}
            env.close()
        print(json.dumps(out))
        """.replace("IDS", repr(list(IDS)))
    )


def test_ids_follow_the_scenario_ids():
    assert reg.env_id("one-door-v0") == "immunav/OneDoor-v0"
    assert reg.env_id("one-door-anywhere-v0") == "immunav/OneDoorAnywhere-v0"
    assert reg.env_id("my_room-v3") == "immunav/MyRoom-v3"
    assert sorted(IDS.values()) == scenarios().ids()


def test_a_fresh_interpreter_registers_every_id_and_imports_no_scenario(fresh):
    variants = {reg.env_id(sid, v) for sid in IDS.values() for v in reg.VARIANTS}
    assert fresh["ids"] == sorted(variants | {"immunav/Scenario-v0"})  # the last a deprecated alias
    assert fresh["scenario_modules"] == ["immunav.scenarios.one_door"]


@pytest.mark.parametrize("gid", sorted(IDS))
def test_gymnasium_make_in_a_fresh_interpreter(fresh, gid):
    r = fresh[gid]
    assert r["ok"] and r["scenario"] == IDS[gid]
    assert r["steps"] == 10_000  # the 1000 s limit at 10 Hz
    assert r["time"] == pytest.approx(0.5)  # kwargs (motion) passed through; 5 steps of 0.1 s
    assert "TimeLimit" in r["wrappers"] and "SingleRobotEnv" in r["wrappers"]


def test_gymnasium_make_after_any_immunav_import_and_make_vec():
    got = _python(
        """
        import json
        import gymnasium
        import immunav.agents  # any immunav import registers the ids
        env = gymnasium.make("immunav/OneDoor-v0", motion="kinematic", max_cycles=3)
        env.reset(seed=1)
        ends = [env.step(3)[3] for _ in range(3)]
        vec = gymnasium.make_vec("immunav/Cluttered-v0", num_envs=2, motion="kinematic")
        obs, _ = vec.reset(seed=0)
        print(json.dumps({"truncated": ends, "vec": list(obs["observation"].shape), "spec": vec.spec.id}))
        """
    )
    assert got == {"truncated": [False, False, True], "vec": [2, 202], "spec": "immunav/Cluttered-v0"}


def test_check_env_sees_a_spec(recwarn):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("immunav/OneDoor-v0", motion="kinematic")
    check_env(env.unwrapped, skip_render_check=True)
    assert env.unwrapped.spec is not None and env.unwrapped.spec.id == "immunav/OneDoor-v0"
    # check_env's own complaint when an env has no spec (another warning naming "spec", e.g. an ImportWarning
    # about find_spec() from a library first imported by this test in its worker, is not about the env)
    about_spec = [str(w.message) for w in recwarn if "not having a spec" in str(w.message)]
    assert not about_spec, about_spec
    env.close()


@pytest.mark.skipif(not hasattr(pettingzoo, "register"), reason="this PettingZoo has no registry")
def test_pettingzoo_make_parallel_and_aec():
    from pettingzoo.test import api_test, parallel_api_test

    par = pettingzoo.make("parallel", "immunav/OneDoor-v0", n_robots=2, motion="kinematic")
    parallel_api_test(par, num_cycles=50)
    assert par.possible_agents == ["robot_0", "robot_1"]
    par.close()
    aec = pettingzoo.make("aec", "immunav/TwoRoom-v0", n_robots=1, motion="kinematic")
    api_test(aec, num_cycles=50)
    aec.close()


def test_registering_again_keeps_what_is_there_and_a_clash_is_named(caplog):
    before = gymnasium.registry["immunav/OneDoor-v0"]
    reg.register_ids()
    assert gymnasium.registry["immunav/OneDoor-v0"] is before

    class Room(Scenario):
        def make_arena(self, rng):  # pragma: no cover - never built
            raise NotImplementedError

    fresh = Registry("scenario", Scenario)
    fresh.register("my-room-v0", Room)
    fresh.register("my_room-v0", Room)
    assert reg.env_ids(fresh) == {"immunav/MyRoom-v0": "my-room-v0"}
    assert "share the env id" in caplog.text and "my_room-v0" in caplog.text


def test_plugins_lists_the_ids(capsys):
    assert cli.main(["plugins"]) == 0
    out = capsys.readouterr().out
    for gid, sid in IDS.items():
        assert any(line.split() == [gid, sid] for line in out.splitlines()), gid


def test_the_readme_lists_every_id():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert [gid for gid in IDS if f"`{gid}`" not in readme] == []


def test_a_third_party_scenario_gets_its_id_lazily(tmp_path):
    """A distribution declaring a scenario entry point (a fake one on sys.path, as pluggy's tests fake them)."""
    (tmp_path / "tiny_room.py").write_text(
        textwrap.dedent(
            """
            from immunav.framework import Arena, Rect, RoomConfig, Scenario, enclosure_walls

            class TinyRoom(Scenario):
                Config = RoomConfig
                description = "a third-party room"

                def make_arena(self, rng):
                    walls = enclosure_walls(1.0, 1.0, doors={"north": [(0.0, 0.22)]})
                    return Arena(boxes=walls, start_regions=(Rect(-0.5, -0.5, 0.5, 0.0),),
                                 goals=(Rect(-10.5, 0.52, 10.5, 10.52),), doors=((0.0, 0.51, 0.22, 1.5707963),),
                                 bounds=Rect(-0.52, -0.52, 0.52, 1.02))
            """
        )
    )
    info = tmp_path / "tiny_room-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: tiny-room\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[immunav.scenarios]\ntiny-room-v2 = tiny_room:TinyRoom\n")
    assert [d.metadata["Name"] for d in md.distributions(path=[str(tmp_path)])] == ["tiny-room"]
    got = _python(
        """
        import json, sys
        import gymnasium, immunav.framework
        listed = "immunav/TinyRoom-v2" in gymnasium.registry
        imported_early = "tiny_room" in sys.modules
        env = gymnasium.make("immunav/TinyRoom-v2", motion="kinematic")
        obs, _ = env.reset(seed=0)
        print(json.dumps({"listed": listed, "imported_early": imported_early, "steps": env.spec.max_episode_steps,
                          "ok": env.observation_space.contains(obs), "module": type(env.unwrapped.parallel.scenario).__module__}))
        """,
        PYTHONPATH=str(tmp_path),
    )
    assert got == {"listed": True, "imported_early": False, "steps": 10_000, "ok": True, "module": "tiny_room"}
