"""The ``immunav`` command line: one module per command, found through the ``immunav.commands`` entry points.

    immunav run --scenario one-door-v0 --arbiter random --seed 0 [--cycles K | --budget-s T] [--episodes N] [--json]
    immunav bench ...   immunav report ...   immunav plot ...   immunav graph ...   immunav plugins

A command is a :class:`Command` (name, one-line help, a function that adds its options to a parser, a handler
that takes the parsed namespace, whose ``argv`` is the command line as typed, and returns the exit code); a
distribution adds one by declaring it in its ``pyproject.toml``::

    [project.entry-points."immunav.commands"]
    my-report = "my_package.cli:COMMAND"

A command's module is imported only when the command runs (or is listed by ``immunav plugins``): ``immunav
--help`` reads each one-line help from the module's source (:mod:`.summaries`).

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
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from importlib import metadata
from typing import Any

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
    return _Commands().all()


class _Commands(Mapping[str, Command]):
    """The installed commands by name, each entry point loaded when its command is first asked for: ``main``
    loads only the command it runs (iterating loads them all, as :func:`commands`). A command that fails to
    load is skipped with a warning, and of two declaring one name the first that loads is kept (warned)."""

    def __init__(self) -> None:
        eps = sorted(metadata.entry_points(group=GROUP), key=lambda e: (_rank(e.name), e.name))
        self.entry_points = eps
        self.names = list(dict.fromkeys(ep.name for ep in eps))
        self._loaded: dict[str, Command | None] = {}

    def get_command(self, name: str) -> Command | None:
        """The command ``name`` (its entry points loaded, warnings printed, once), or None."""
        if name not in self._loaded:
            self._loaded[name] = self._load(name)
        return self._loaded[name]

    def _load(self, name: str) -> Command | None:
        kept: Command | None = None
        for ep in self.entry_points:
            if ep.name != name:
                continue
            try:
                cmd = ep.load()
                if not isinstance(cmd, Command):
                    raise TypeError(f"{ep.value} is a {type(cmd).__name__}, not an immunav.framework.cli.Command")
            except Exception as exc:  # a broken third-party command must not take the others down
                print(f"immunav: warning: command {ep.name!r} could not be loaded: {exc}", file=sys.stderr)
                continue
            if kept is not None:
                print(
                    f"immunav: warning: command {ep.name!r} is declared twice; keeping {kept.origin}", file=sys.stderr
                )
                continue
            dist = getattr(ep, "dist", None)
            origin = "built in" if dist is None or dist.name == "immunav" else f"{dist.name} {dist.version}"
            kept = Command(ep.name, cmd.help, cmd.configure, cmd.handler, origin)
        return kept

    def summary(self, name: str) -> str | None:
        """The one-line help of ``name`` for ``immunav --help``: read from its module's source when it can be
        (:mod:`.summaries`), which imports nothing; else from the loaded command (None: it does not load)."""
        if name not in self._loaded:
            from .summaries import static_help

            values = [ep.value for ep in self.entry_points if ep.name == name]
            if len(values) == 1 and values[0].partition(":")[0].strip() not in sys.modules:
                text = static_help(values[0])
                if text is not None:
                    return text
        cmd = self.get_command(name)
        return None if cmd is None else cmd.help

    def all(self) -> dict[str, Command]:
        out = {}
        for name in self.names:
            cmd = self.get_command(name)
            if cmd is not None:
                out[name] = cmd
        return out

    def __getitem__(self, name: str) -> Command:
        cmd = self.get_command(name) if name in self.names else None
        if cmd is None:
            raise KeyError(name)
        return cmd

    def __iter__(self) -> Iterator[str]:
        return iter(self.all())

    def __len__(self) -> int:
        return len(self.all())


def _rank(name: str) -> int:
    return _BUILT_IN_ORDER.index(name) if name in _BUILT_IN_ORDER else len(_BUILT_IN_ORDER)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``immunav run: error: ...``) and exit code 2."""

    def error(self, message: str):  # never returns: exits with code 2
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _add_debug(ap: argparse.ArgumentParser, default: object) -> None:
    if not any("--debug" in act.option_strings for act in ap._actions):
        ap.add_argument("--debug", action="store_true", default=default, help="print the traceback behind a failure")


def build_parser(found: Mapping[str, Command] | None = None) -> argparse.ArgumentParser:
    """The whole command line's parser, every command's options added (``found``: default :func:`commands`)."""
    found = commands() if found is None else found
    ap, sub = _top_parser()
    for cmd in found.values():
        _add_command(sub, cmd)
    return ap


def _top_parser() -> tuple[argparse.ArgumentParser, Any]:
    ap = _Parser(
        prog="immunav",
        description="Robots that find and pass a door, choosing behaviours through "
        "pluggable arbiters (idiotypic immune network, ...).",
    )
    ap.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    _add_debug(ap, False)
    return ap, ap.add_subparsers(dest="command", metavar="COMMAND", required=True)


def _add_command(sub: Any, cmd: Command) -> None:
    sp = sub.add_parser(cmd.name, help=cmd.help, description=cmd.help)
    cmd.configure(sp)
    _add_debug(sp, argparse.SUPPRESS)  # so `immunav run ... --debug` works too, without hiding `immunav --debug`


_TOP_FLAGS = ("--verbose", "--debug")  # the top-level options besides --help; none takes a value


def _chosen(argv: Sequence[str], names: Sequence[str]) -> str | None:
    """The command ``argv`` runs when only top-level flags other than help come before it, else None."""
    for tok in argv:
        if tok in names:
            return tok
        plain = tok.startswith("-") and not tok.startswith("--") and len(tok) > 1 and set(tok[1:]) == {"v"}
        if not plain and not (len(tok) > 2 and any(flag.startswith(tok) for flag in _TOP_FLAGS)):
            return None  # a help request, a typo, "--", an option with "=": let the whole parser decide
    return None


def _parser_for(argv: Sequence[str], found: _Commands) -> argparse.ArgumentParser:
    """The parser ``main`` needs for ``argv``: only the command it runs is loaded and configured, the others
    are bare names; without one (``--help``, an error), every command with its one-line help, none configured
    (argparse reads no more of them), the summaries read without importing the commands (:mod:`.summaries`)."""
    ap, sub = _top_parser()
    name = _chosen(argv, found.names)
    run = found.get_command(name) if name is not None else None
    for other in found.names:
        if run is not None:
            if other == name:
                _add_command(sub, run)
            else:
                sub.add_parser(other, add_help=False)
            continue
        text = found.summary(other)
        if text is not None:
            sub.add_parser(other, help=text, description=text)
    return ap


def main(argv: Sequence[str] | None = None, *, limits: WorkLimits | None = None) -> int:
    """Run one command; returns its exit code (see :mod:`.failures`: ``--help`` 0, a malformed command line 2,
    ...) and never raises, so it can be called in-process. ``limits`` caps the work of this call (short
    simulations, few runs, batch tasks in this process: :mod:`immunav.framework.runner.limits`), for tests and
    fuzzing; past its ``runs`` a :class:`~immunav.framework.runner.limits.LimitReached` is raised."""
    from .failures import EXIT_USAGE, Stopped, explain, stop_on_signals

    found = _Commands()
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        a = _parser_for(args, found).parse_args(args)
    except SystemExit as exc:  # argparse has printed its one line (or the help)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else EXIT_USAGE)
    a.argv = args  # what was typed, for provenance records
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
