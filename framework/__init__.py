"""immunav's engine: world, robot, sensors, behaviours, door detection, registries and runners.

It imports no concrete arbiter or scenario; those are plugins (``immunav.agents``, ``immunav.scenarios`` and
third-party packages) found through entry points. Importing it registers one Gymnasium and PettingZoo id per
installed scenario (``immunav/OneDoor-v0`` …, :mod:`.envs.registration`), reading entry-point names only.
"""

from __future__ import annotations

import logging as _logging
from importlib import metadata as _metadata

from .analysis.graph import analyse as analyse_graph
from .analysis.graph import build_graph, export_graph
from .errors import DataError, ImmunavError, InputError, PluginFailure
from .nav.antigens import N_ANTIGENS, Antigen, AntigenParams, compute_antigens
from .nav.behaviours import BEHAVIOUR_SETS, N_BEHAVIOURS, Behaviour, BehaviourParams, BehaviourRunner
from .nav.door import DoorTracker, TrackedDoor, detect_doors
from .plugins.arbiter import Arbiter, ArbiterContext, NoConfig, Observation
from .plugins.config import ConfigError, make_config
from .plugins.registry import PluginError, Registry, arbiters, scenarios
from .plugins.scenario import RoomConfig, Scenario, ScenarioError
from .runner.episode import EpisodeResult, RunMetrics, RunResult, run_cycles, run_episode
from .runner.sim_options import sim_config
from .runner.simulation import DoorParams, Protocol, RobotMetrics, SimConfig, Simulation, fitness
from .sim.geometry import Arena, Box, Cylinder, Rect, enclosure_walls
from .sim.robot import RobotSpec
from .sim.sensors import LaserSpec, Readings, SonarSpec
from .sim.world import Collision, World, WorldConfig

_log = _logging.getLogger(__name__)

try:
    __version__ = _metadata.version("immunav")
except _metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"

__all__ = [
    "__version__",
    "Antigen",
    "AntigenParams",
    "Arbiter",
    "ArbiterContext",
    "Arena",
    "BEHAVIOUR_SETS",
    "Behaviour",
    "BehaviourParams",
    "BehaviourRunner",
    "Box",
    "Collision",
    "ConfigError",
    "DataError",
    "DoorParams",
    "ImmunavError",
    "InputError",
    "PluginFailure",
    "Protocol",
    "Cylinder",
    "DoorTracker",
    "EpisodeResult",
    "LaserSpec",
    "N_ANTIGENS",
    "N_BEHAVIOURS",
    "NoConfig",
    "Observation",
    "PluginError",
    "Readings",
    "Rect",
    "Registry",
    "RobotMetrics",
    "RobotSpec",
    "RoomConfig",
    "Scenario",
    "ScenarioError",
    "SimConfig",
    "Simulation",
    "SonarSpec",
    "TrackedDoor",
    "World",
    "WorldConfig",
    "arbiters",
    "compute_antigens",
    "detect_doors",
    "enclosure_walls",
    "fitness",
    "make_config",
    "run_episode",
    "run_cycles",
    "sim_config",
    "RunMetrics",
    "RunResult",
    "scenarios",
    "analyse_graph",
    "build_graph",
    "export_graph",
    "parallel_env",
    "env",
    "gym_env",
    "ArbiterPolicy",
    "ObservationEncoder",
    "env_ids",
]

# The PettingZoo and Gymnasium front ends import those libraries; load them on first use only.
_LAZY = {
    "parallel_env": ".envs.pz_env",
    "env": ".envs.pz_env",
    "gym_env": ".envs.gym_wrapper",
    "ArbiterPolicy": ".envs.policies",
    "ObservationEncoder": ".envs.spaces",
    "env_ids": ".envs.registration",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _register_env_ids() -> None:
    """One Gymnasium (and PettingZoo) id per installed scenario, ``immunav/OneDoor-v0`` …: reads entry-point
    names only, imports no scenario (:mod:`.envs.registration`). A failure is logged, never raised on import."""
    try:
        from .envs.registration import register_ids

        register_ids()
    except Exception as exc:  # a broken third-party distribution must not make the framework unimportable
        _log.warning("could not register the Gymnasium/PettingZoo ids: %s: %s", type(exc).__name__, exc)


_register_env_ids()
