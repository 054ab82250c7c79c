"""immunav's engine: world, robot, sensors, behaviours, door detection, registries and runners.

It imports no concrete arbiter or scenario; those are plugins (``immunav.agents``, ``immunav.scenarios`` and
third-party packages) found through entry points. Every name of ``__all__`` loads on first use (PEP 562), so
``import immunav.framework`` imports neither the compiled kernels (numba), networkx, Gymnasium nor PettingZoo.

The Gymnasium and PettingZoo ids of every installed scenario (``immunav/OneDoor-v0`` …,
:mod:`.envs.registration`) are registered as soon as the library is there: at once if Gymnasium (PettingZoo)
is already imported, otherwise right after it is first imported (a post-import hook on ``sys.meta_path``,
removed once it has fired), reading entry-point names only.
"""

from __future__ import annotations

import logging as _logging
from importlib import metadata as _metadata
from typing import TYPE_CHECKING, Any

from .envs._hooks import register_ids_when_imported as _register_ids_when_imported

if TYPE_CHECKING:  # the names as mypy and editors see them; at run time they load on first use
    from .analysis.graph import analyse as analyse_graph
    from .analysis.graph import build_graph, export_graph
    from .envs.gym_wrapper import gym_env
    from .envs.policies import ArbiterPolicy
    from .envs.pz_env import env, parallel_env
    from .envs.registration import env_ids
    from .envs.spaces import ObservationEncoder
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

_LAZY: dict[str, tuple[str, str]] = {
    "analyse_graph": (".analysis.graph", "analyse"),
    "DataError": (".errors", "DataError"),
    "ImmunavError": (".errors", "ImmunavError"),
    "InputError": (".errors", "InputError"),
    "PluginFailure": (".errors", "PluginFailure"),
    "sim_config": (".runner.sim_options", "sim_config"),
    "DoorParams": (".runner.simulation", "DoorParams"),
    "Protocol": (".runner.simulation", "Protocol"),
    "build_graph": (".analysis.graph", "build_graph"),
    "export_graph": (".analysis.graph", "export_graph"),
    "N_ANTIGENS": (".nav.antigens", "N_ANTIGENS"),
    "Antigen": (".nav.antigens", "Antigen"),
    "AntigenParams": (".nav.antigens", "AntigenParams"),
    "compute_antigens": (".nav.antigens", "compute_antigens"),
    "BEHAVIOUR_SETS": (".nav.behaviours", "BEHAVIOUR_SETS"),
    "N_BEHAVIOURS": (".nav.behaviours", "N_BEHAVIOURS"),
    "Behaviour": (".nav.behaviours", "Behaviour"),
    "BehaviourParams": (".nav.behaviours", "BehaviourParams"),
    "BehaviourRunner": (".nav.behaviours", "BehaviourRunner"),
    "DoorTracker": (".nav.door", "DoorTracker"),
    "TrackedDoor": (".nav.door", "TrackedDoor"),
    "detect_doors": (".nav.door", "detect_doors"),
    "Arbiter": (".plugins.arbiter", "Arbiter"),
    "ArbiterContext": (".plugins.arbiter", "ArbiterContext"),
    "NoConfig": (".plugins.arbiter", "NoConfig"),
    "Observation": (".plugins.arbiter", "Observation"),
    "ConfigError": (".plugins.config", "ConfigError"),
    "make_config": (".plugins.config", "make_config"),
    "PluginError": (".plugins.registry", "PluginError"),
    "Registry": (".plugins.registry", "Registry"),
    "arbiters": (".plugins.registry", "arbiters"),
    "scenarios": (".plugins.registry", "scenarios"),
    "RoomConfig": (".plugins.scenario", "RoomConfig"),
    "Scenario": (".plugins.scenario", "Scenario"),
    "ScenarioError": (".plugins.scenario", "ScenarioError"),
    "EpisodeResult": (".runner.episode", "EpisodeResult"),
    "RunMetrics": (".runner.episode", "RunMetrics"),
    "RunResult": (".runner.episode", "RunResult"),
    "run_cycles": (".runner.episode", "run_cycles"),
    "run_episode": (".runner.episode", "run_episode"),
    "RobotMetrics": (".runner.simulation", "RobotMetrics"),
    "SimConfig": (".runner.simulation", "SimConfig"),
    "Simulation": (".runner.simulation", "Simulation"),
    "fitness": (".runner.simulation", "fitness"),
    "Arena": (".sim.geometry", "Arena"),
    "Box": (".sim.geometry", "Box"),
    "Cylinder": (".sim.geometry", "Cylinder"),
    "Rect": (".sim.geometry", "Rect"),
    "enclosure_walls": (".sim.geometry", "enclosure_walls"),
    "RobotSpec": (".sim.robot", "RobotSpec"),
    "LaserSpec": (".sim.sensors", "LaserSpec"),
    "Readings": (".sim.sensors", "Readings"),
    "SonarSpec": (".sim.sensors", "SonarSpec"),
    "Collision": (".sim.world", "Collision"),
    "World": (".sim.world", "World"),
    "WorldConfig": (".sim.world", "WorldConfig"),
    "parallel_env": (".envs.pz_env", "parallel_env"),
    "env": (".envs.pz_env", "env"),
    "gym_env": (".envs.gym_wrapper", "gym_env"),
    "ArbiterPolicy": (".envs.policies", "ArbiterPolicy"),
    "ObservationEncoder": (".envs.spaces", "ObservationEncoder"),
    "env_ids": (".envs.registration", "env_ids"),
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module, __name__), attr)
        globals()[name] = value  # later lookups are plain attribute reads
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})


_register_ids_when_imported()
