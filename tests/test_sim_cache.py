"""The per-process simulation cache (batch/sim_cache.py): a run that raises, for one robot, a team or an
offline-training evaluation, leaves no half-run client behind; a run that ends well keeps it for the next."""

from __future__ import annotations

import pytest

from immunav.agents.idiotypic import training
from immunav.agents.idiotypic.mappings import default_mapping
from immunav.framework import SimConfig, WorldConfig
from immunav.framework.batch import cached_simulation, plan_jobs, run_job, sim_config_to_dict, worker

SIM = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=5.0)


class Boom(Exception):
    pass


def _boom(*args, **kwargs):
    raise Boom("half-way")


def test_a_block_that_raises_drops_and_closes_the_client_and_one_that_ends_well_keeps_it():
    simd = sim_config_to_dict(SIM)
    with cached_simulation("one-door-v0", {}, simd) as first:
        pass
    with cached_simulation("one-door-v0", {}, simd) as again:
        assert again is first  # kept
    with pytest.raises(Boom), cached_simulation("one-door-v0", {}, simd) as sim:
        sim.reset(0)  # half-way through a run: connected, bodies built
        assert sim.world.physics.connected
        raise Boom
    assert not sim.world.physics.connected
    with cached_simulation("one-door-v0", {}, simd) as fresh:
        assert fresh is not sim


@pytest.mark.parametrize("robots", [1, 3], ids=["one robot", "a team"])
def test_a_job_that_raises_half_way_leaves_a_fresh_client_for_the_next(monkeypatch, robots):
    job = plan_jobs(["random"], ["one-door-v0"], [0], SIM, robots=robots)[0]
    key = (job.config["scenario"], job.config["scenario_options"], job.config["sim"], robots)
    run_job(job.to_dict())  # builds and caches the client
    with cached_simulation(*key) as before:
        pass
    monkeypatch.setattr(worker, "run_cycles", _boom)
    with pytest.raises(Boom):
        run_job(job.to_dict())
    assert not before.world.physics.connected
    with cached_simulation(*key) as after:
        assert after is not before


def test_an_evaluation_of_the_trainer_that_raises_drops_its_client(monkeypatch):
    simd = sim_config_to_dict(SIM)
    item = {"mapping": default_mapping().to_dict(), "arbiter_options": {"learn": False}}
    item |= {"scenario": "one-door-v0", "seed": 0, "sim": simd}
    training.evaluate(item)
    with cached_simulation("one-door-v0", {}, simd) as before:
        pass
    monkeypatch.setattr(training, "run_cycles", _boom)
    with pytest.raises(Boom):
        training.evaluate(item)
    assert not before.world.physics.connected
    with cached_simulation("one-door-v0", {}, simd) as after:
        assert after is not before
