"""The ``immunav`` command line: one module per command, found through the ``immunav.commands`` entry points.

    immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
    immunav bench ...   immunav report ...   immunav plot ...   immunav graph ...   immunav plugins

A command is a :class:`Command` (name, one-line help, a function that adds its options to a parser, a handler
that takes the parsed namespace, whose ``argv`` is the command line as typed, and returns the exit code); a distribution adds one by declaring it in its ``pyproject.toml``::

    [project.entry-points."immunav.commands"]
    my-report = "my_package.cli:COMMAND"

Every user error (an unknown name, a bad number, an impossible setting, a file that cannot be read or
written) prints one line saying what is allowed and exits with code 2, without a traceback; a plugin's own
exception is one line naming the plugin, exit code 1; SIGINT, SIGTERM and SIGHUP stop a command with one line
and 128 + the signal's number. ``--debug`` (before or after the command) prints the traceback behind a failure.
The codes: :mod:`.failures`.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib import metadata

from ..errors import ImmunavError, InputError, exit_code
from ..runner.limits import WorkLimits, work_limits

__all__ = ["main", "build_parser", "Command", "UsageError", "commands"]

log = logging.getLogger(__name__)

GROUP = "immunav.commands"
_BUILT_IN_ORDER = ("run", "bench", "report", "plot", "graph", "plugins")  # the framework's own; then the others by name


class UsageError(InputError):
    """A mistake in what the user asked for on the command line: printed as one line, exit code 2 (an
    :class:`~immunav.framework.errors.InputError`)."""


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


def _add_debug(ap: argparse.ArgumentParser, default: object) -> None:
    if not any("--debug" in act.option_strings for act in ap._actions):
        ap.add_argument("--debug", action="store_true", default=default, help="print the traceback behind a failure")


def build_parser(found: dict[str, Command] | None = None) -> argparse.ArgumentParser:
    found = commands() if found is None else found
    ap = _Parser(
        prog="immunav",
        description="Robots that find and pass a door, choosing behaviours through "
        "pluggable arbiters (idiotypic immune network, ...).",
    )
    ap.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    _add_debug(ap, False)
    sub = ap.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for cmd in found.values():
        sp = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
        cmd.configure(sp)
        _add_debug(sp, argparse.SUPPRESS)  # so `immunav run ... --debug` works too, without hiding `immunav --debug`
    return ap


def main(argv: Sequence[str] | None = None, *, limits: WorkLimits | None = None) -> int:
    """Run one command; returns its exit code (see :mod:`.failures`: ``--help`` 0, a malformed command line 2,
    ...) and never raises, so it can be called in-process. ``limits`` caps the work of this call (short
    simulations, few runs, batch tasks in this process: :mod:`immunav.framework.runner.limits`), for tests and
    fuzzing; past its ``runs`` a :class:`~immunav.framework.runner.limits.LimitReached` is raised."""
    from .failures import EXIT_USAGE, Stopped, explain, stop_on_signals

    found = commands()
    try:
        a = build_parser(found).parse_args(argv)
    except SystemExit as exc:  # argparse has printed its one line (or the help)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    a.argv = list(sys.argv[1:] if argv is None else argv)  # what was typed, for provenance records
    a.commands = found
    logging.basicConfig(
        level=[logging.WARNING, logging.INFO, logging.DEBUG][min(a.verbose, 2)],
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        with stop_on_signals(), work_limits(limits):
            return found[a.command].handler(a)
    except ImmunavError as exc:  # every user-facing error, one line, the code of its kind
        print(f"immunav {a.command}: error: {exc}", file=sys.stderr)
        return exit_code(exc)
    except Stopped as exc:
        print(f"immunav {a.command}: stopped by {exc.name}{f': {exc.detail}' if exc.detail else ''}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"immunav {a.command}: interrupted (SIGINT)", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `immunav plugins | head -1`: the reader left; say nothing more
        _silence_stdout()
        return 141
    except Exception as exc:
        code, line = explain(exc, a.command, getattr(a, "debug", False))
        print(line, file=sys.stderr)
        return code


def _silence_stdout() -> None:
    """Point stdout at /dev/null so the interpreter's final flush does not fail again (Python's advice)."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a file (under a test harness)
        pass
