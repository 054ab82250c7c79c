"""``immunav plugins``: every arbiter, scenario, command and training method that is installed, with where it comes from, and the
Gymnasium/PettingZoo id of each scenario (:mod:`..envs.registration`)."""

from __future__ import annotations

import argparse

from ..plugins.registry import arbiters, scenarios
from . import Command, commands

__all__ = ["COMMAND"]


def _plugins(a: argparse.Namespace) -> int:
    """Every arbiter and scenario: id, version, origin, description (a plugin that failed, with its error); each
    scenario's Gymnasium/PettingZoo id; every command."""
    for title, reg in (("arbiters", arbiters()), ("scenarios", scenarios())):
        print(f"{title}:")
        for info in reg.infos():
            version = "?" if info.version is None else f"v{info.version}"
            text = f"FAILED TO LOAD: {info.error}" if info.error else info.description
            print(f"  {info.id:<20} {version:<4} {info.origin:<28} {text}")
    from ..envs.registration import env_ids

    print("env ids (gymnasium.make: one robot; pettingzoo.make('parallel' | 'aec', ...): many):")
    for gid, sid in env_ids(scenarios()).items():
        print(f"  {gid:<28} {sid}")
    print("commands:")
    for cmd in (getattr(a, "commands", None) or commands()).values():
        print(f"  {cmd.name:<20} {'':<4} {cmd.origin:<28} {cmd.help}")
    from .train import train_methods

    print("train methods (immunav train --method NAME):")
    for m in train_methods().values():
        print(f"  {m.name:<20} {'':<4} {m.origin:<28} {m.help}; --budget: {m.budget_unit}")
    return 0


COMMAND = Command(
    "plugins", "list arbiters, scenarios, commands and training methods with their origin", lambda ap: None, _plugins
)
