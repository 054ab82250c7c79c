"""immunav's engine: world, robot, sensors, behaviours, door detection, registries and runners.

It imports no concrete arbiter or scenario; those are plugins (``immunav.agents``, ``immunav.scenarios`` and
third-party packages) found through entry points.
"""

from __future__ import annotations

from .antigens import N_ANTIGENS, Antigen, AntigenParams, compute_antigens
from .arbiter import Arbiter, ArbiterContext, NoConfig, Observation
from .behaviours import BEHAVIOUR_SETS, N_BEHAVIOURS, Behaviour, BehaviourParams, BehaviourRunner
from .config import ConfigError, make_config
from .door import DoorTracker, TrackedDoor, detect_doors
from .graph import analyse as analyse_graph, build_graph, export_graph
from .episode import EpisodeResult, RunMetrics, RunResult, run_cycles, run_episode
from .geometry import Arena, Box, Cylinder, Rect, enclosure_walls
from .registry import PluginError, Registry, arbiters, scenarios
from .robot import RobotSpec
from .scenario import Scenario, ScenarioError
from .sensors import LaserSpec, Readings, SonarSpec
from .simulation import RobotMetrics, SimConfig, Simulation, fitness
from .world import Collision, World, WorldConfig

__all__ = [
    "Antigen", "AntigenParams", "Arbiter", "ArbiterContext", "Arena", "BEHAVIOUR_SETS", "Behaviour", "BehaviourParams", "BehaviourRunner", "Box",
    "Collision", "ConfigError", "Cylinder", "DoorTracker", "EpisodeResult", "LaserSpec", "N_ANTIGENS",
    "N_BEHAVIOURS", "NoConfig", "Observation", "PluginError", "Readings", "Rect", "Registry", "RobotMetrics",
    "RobotSpec", "Scenario", "ScenarioError", "SimConfig", "Simulation", "SonarSpec", "TrackedDoor", "World",
    "WorldConfig", "arbiters", "compute_antigens", "detect_doors", "enclosure_walls", "fitness", "make_config",
    "run_episode", "run_cycles", "RunMetrics", "RunResult", "scenarios", "analyse_graph", "build_graph", "export_graph",
    "parallel_env", "env", "gym_env", "ArbiterPolicy",
]

# The PettingZoo and Gymnasium front ends import those libraries; load them on first use only.
_LAZY = {"parallel_env": ".pz_env", "env": ".pz_env", "gym_env": ".gym_wrapper", "ArbiterPolicy": ".policies"}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
