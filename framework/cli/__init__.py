"""The ``immunav`` command line: one module per command, found through the ``immunav.commands`` entry points.

    immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
    immunav bench ...   immunav report ...   immunav plot ...   immunav graph ...   immunav plugins

A command is a :class:`Command` (name, one-line help, a function that adds its options to a parser, a handler
that takes the parsed namespace, whose ``argv`` is the command line as typed, and returns the exit code); a distribution adds one by declaring it in its ``pyproject.toml``::

    [project.entry-points."immunav.commands"]
    my-report = "my_package.cli:COMMAND"

Every user error (an unknown name, a bad number, an impossible setting) prints one line saying what is
allowed and exits with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata

__all__ = ["main", "build_parser", "Command", "UsageError", "commands"]

log = logging.getLogger(__name__)

GROUP = "immunav.commands"
_BUILT_IN_ORDER = ("run", "bench", "report", "plot", "graph", "plugins")  # the framework's own; then the others by name


class UsageError(Exception):
    """A mistake in what the user asked for: printed as one line, exit code 2."""


@dataclass(frozen=True)
class Command:
    """One ``immunav`` subcommand."""

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    handler: Callable[[argparse.Namespace], int]
    origin: str = "built in"


def commands() -> dict[str, Command]:
    """Every installed command by name, built-ins first; one that fails to load is skipped with a warning."""
    found: dict[str, Command] = {}
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: (_rank(e.name), e.name)):
        try:
            cmd = ep.load()
            if not isinstance(cmd, Command):
                raise TypeError(f"{ep.value} is a {type(cmd).__name__}, not an immunav.framework.cli.Command")
        except Exception as exc:  # a broken third-party command must not take the others down
            print(f"immunav: warning: command {ep.name!r} could not be loaded: {exc}", file=sys.stderr)
            continue
        dist = getattr(ep, "dist", None)
        origin = "built in" if dist is None or dist.name == "immunav" else f"{dist.name} {dist.version}"
        if ep.name in found:
            print(
                f"immunav: warning: command {ep.name!r} is declared twice; keeping {found[ep.name].origin}",
                file=sys.stderr,
            )
            continue
        found[ep.name] = Command(ep.name, cmd.help, cmd.configure, cmd.handler, origin)
    return found


def _rank(name: str) -> int:
    return _BUILT_IN_ORDER.index(name) if name in _BUILT_IN_ORDER else len(_BUILT_IN_ORDER)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``immunav run: error: ...``) and exit code 2."""

    def error(self, message: str):  # never returns: exits with code 2
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser(found: dict[str, Command] | None = None) -> argparse.ArgumentParser:
    found = commands() if found is None else found
    ap = _Parser(
        prog="immunav",
        description="Robots that find and pass a door, choosing behaviours through "
        "pluggable arbiters (idiotypic immune network, ...).",
    )
    ap.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in found.values():
        cmd.configure(sub.add_parser(cmd.name, help=cmd.help, description=cmd.help))
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    from ..plugins.config import ConfigError
    from ..plugins.registry import PluginError
    from ..plugins.scenario import ScenarioError
    from ..sim.world import DisplayError

    found = commands()
    a = build_parser(found).parse_args(argv)
    a.argv = list(sys.argv[1:] if argv is None else argv)  # what was typed, for provenance records
    a.commands = found
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(a.verbose, 2)],
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return found[a.command].handler(a)
    except (UsageError, ConfigError, PluginError, ScenarioError, DisplayError) as exc:
        print(f"immunav {a.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
