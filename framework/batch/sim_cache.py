"""This process's simulations, one per (scenario, options, settings, robots), kept from run to run.

A world rebuilt from a seed is bit-identical (``docs/design.md``), so a worker reuses one PyBullet client for
every run of one configuration. :func:`cached_simulation` lends it for one run; a run stopped half-way (any
exception: an error, a timeout, an interrupt) drops it, so the next run gets a fresh client rather than a
half-run one. Used by :func:`~.worker.run_job` (``immunav bench``) and the offline trainer's evaluations.
"""

from __future__ import annotations

import atexit
import contextlib
from collections.abc import Iterator
from typing import Any

from ..plugins.registry import scenarios
from ..runner.simulation import Simulation
from .sim_json import canonical, sim_config_from_dict

__all__ = ["cached_simulation", "close_simulations"]

_SIMS: dict[str, Simulation] = {}


@contextlib.contextmanager
def cached_simulation(
    scenario: str, scenario_options: dict[str, Any], sim: dict[str, Any], robots: int = 1
) -> Iterator[Simulation]:
    """``with cached_simulation(id, options, sim_dict) as s: run_cycles(..., sim=s)``: the cached
    :class:`Simulation` (built on first use); dropped and closed if the block raises anything."""
    key = canonical([scenario, scenario_options, sim, robots])
    found = _SIMS.get(key)
    if found is None:
        found = _SIMS[key] = Simulation(
            scenarios().create(scenario, scenario_options), robots, sim_config_from_dict(sim)
        )
    try:
        yield found
    except BaseException:  # stopped half-way: the next run gets a fresh client
        _drop(found)
        raise


def _drop(sim: Simulation) -> None:
    for key, cached in list(_SIMS.items()):
        if cached is sim:
            del _SIMS[key]
    try:
        sim.close()
    except Exception:  # a client already broken: nothing more to release
        pass


def close_simulations() -> None:
    """Close and forget every cached simulation (done at exit)."""
    for sim in _SIMS.values():
        sim.close()
    _SIMS.clear()


atexit.register(close_simulations)
