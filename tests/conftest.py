"""Headless always: PyBullet runs in DIRECT mode everywhere; matplotlib (when used) draws with Agg.

Every test gets a Ray temporary folder of its own (``RAY_TMPDIR``, inherited by the commands it starts): Ray
keeps the address of the last cluster started on a machine in that folder, and a ``ray.init()`` with no
address joins whatever cluster it finds there, so two tests running at once (``pytest -n 2``), or a test and
a cluster of the user's, would otherwise join each other's. The folder's path is short: Ray puts Unix
sockets in it, whose paths may not exceed ~107 characters.
"""

import os
import shutil
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(autouse=True)
def _own_ray_folder(monkeypatch):
    folder = tempfile.mkdtemp(prefix="ray-", dir="/tmp" if os.path.isdir("/tmp") else None)
    monkeypatch.setenv("RAY_TMPDIR", folder)
    yield
    shutil.rmtree(folder, ignore_errors=True)


def pytest_sessionstart(session):
    """Compile the simulation's kernels once, before pytest-xdist starts its workers, when numba's disk cache has
    no machine code for them (a fresh checkout, a changed kernel file). Otherwise each of the two workers, and
    every command line a test starts meanwhile, compiles the same kernels at the same time on two cores: the
    first run of the suite took ~35 s longer than the next instead of the ~20 s of one compile."""
    if hasattr(session.config, "workerinput"):  # a worker: the controller has done it
        return
    _compile_kernels()


def _compile_kernels() -> None:
    from immunav.framework.sim import arena_kernels, kernels, lazy_kernels, nav_kernels

    kernel_modules = (kernels, nav_kernels, arena_kernels)
    found = [v for m in kernel_modules for v in vars(m).values() if hasattr(v, "py_func") and hasattr(v, "_cache")]
    if all(lazy_kernels._cached(k) for k in found):
        return
    from dataclasses import replace

    import gymnasium

    from immunav.framework import SimConfig, Simulation, WorldConfig, arbiters, scenarios

    scenario = scenarios().create("one-door")
    for motion in ("kinematic", "dynamic"):  # the paths every test takes: 1 and 4 robots, both motion modes
        for n in (1, 4):
            with Simulation(scenario, n, SimConfig(world=replace(WorldConfig(), motion=motion))) as sim:
                arbs = [arbiters().create("idiotypic") for _ in range(n)]
                for a in arbs:
                    a.setup(sim.arbiter_context)
                sim.reset(3)
                for i, a in enumerate(arbs):
                    a.reset(sim.arbiter_rng(i))
                for _ in range(20):
                    sim.step(behaviours={i: arbs[i].decide(sim.observations[i]) for i in sim.active()})
    for mode in ("sync", "vector_entry_point"):  # the envs' flat observations, one arena and many
        env = gymnasium.make_vec("immunav/OneDoorFlat-v0", num_envs=2, vectorization_mode=mode)
        env.reset(seed=1)
        for _ in range(5):
            env.step(env.action_space.sample())
        env.close()
