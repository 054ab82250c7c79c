"""An env dropped without ``close()`` releases its PyBullet client (each holds ~35 MB)."""

from __future__ import annotations

import gc

import gymnasium
import pybullet as p

import immunav.framework  # noqa: F401  (registers the ids)
from immunav.framework.envs.pz_env import parallel_env


def _connected(client: int) -> bool:
    return bool(p.getConnectionInfo(physicsClientId=client)["isConnected"])


def test_dropped_envs_release_their_clients_and_close_stays_safe_twice():
    clients = []
    for _ in range(5):
        env = gymnasium.make("immunav/OneDoor-v0", motion="kinematic")
        env.reset(seed=0)
        clients.append(env.unwrapped.parallel.sim.world.client)
        del env  # dropped, never closed
    pz = parallel_env("one-door-v0", 2, motion="kinematic")
    pz.reset(seed=1)
    clients.append(pz.sim.world.client)
    del pz
    gc.collect()
    assert clients and not any(_connected(c) for c in clients)
    kept = parallel_env("one-door-v0", 1, motion="kinematic")
    kept.reset(seed=2)
    client = kept.sim.world.client
    assert _connected(client)  # a live env keeps its client
    kept.close()
    kept.close()
    assert not _connected(client)
