"""``immunav train``: one command for every training method, each a plugin of the ``immunav.train_methods`` group.

    immunav train [--method cma] --out FILE [--budget N] [--seed S] [--holdout-seeds N] [--resume]
                  [--method-opt KEY=VALUE ...] [the method's own flags] [--no-progress] [--json]

A method is a :class:`TrainMethod` (name, one-line help, its budget's unit, the file it writes, a function that
adds its own flags, a handler); a distribution adds one by declaring it in its ``pyproject.toml``::

    [project.entry-points."immunav.train_methods"]
    my-method = "my_package.training:METHOD"

The entry points are read when the command line is built and a method's module is imported then (keep its heavy
imports inside the handler). The flags every method shares are this command's: ``--out`` (the file the matching
arbiter loads; ``FILE.state`` beside it holds an unfinished run), ``--resume``, ``--budget`` (in the method's
unit, which ``--help`` lists), ``--seed``, ``--holdout-seeds`` (judged on seeds ``0..N-1``, disjoint from the
training seeds), ``--no-progress``, ``--json``; other options come as the method's own flags or as
``--method-opt KEY=VALUE``. A flag of another method than the chosen one is refused. The built-in methods are
documented in ``docs/training.md``.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from ..validation import MAX_COUNT, bounded_int, check_writable
from . import Command, UsageError

__all__ = ["COMMAND", "GROUP", "DEFAULT_METHOD", "TrainMethod", "train_methods", "check_out", "state_path"]

GROUP = "immunav.train_methods"
DEFAULT_METHOD = "cma"
MAX_HOLDOUT_SEEDS = 1000  # held-out seeds 0..N-1 stay below every method's training seeds (>= 1000)


@dataclass(frozen=True)
class TrainMethod:
    """One training method of ``immunav train``.

    ``configure`` adds the method's own flags to its argument group (they must not clash with another method's);
    ``handler(args, options)`` trains and returns the exit code: ``args`` is the parsed command line (the shared
    flags: ``out``, ``resume``, ``budget``, ``seed``, ``holdout_seeds``, ``no_progress``, ``json``, and the
    method's own), ``options`` the ``--method-opt`` pairs as text; an unknown key should be an
    :class:`~immunav.framework.cli.UsageError` that lists the valid ones. ``budget_unit`` says what ``--budget``
    counts, ``output`` what ``--out`` is and which arbiter loads it."""

    name: str
    help: str
    budget_unit: str
    output: str
    configure: Callable[[Any], None]
    handler: Callable[[argparse.Namespace, dict[str, str]], int]
    origin: str = "built in"
    options: dict[str, str] = field(default_factory=dict)  # --method-opt keys and their help, for --help
    budget_max: int = MAX_COUNT  # the largest --budget


def train_methods() -> dict[str, TrainMethod]:
    """Every installed training method by name (the default first); one that fails to load is skipped with a
    warning, and of a name declared twice the first is kept."""
    found: dict[str, TrainMethod] = {}
    for ep in sorted(metadata.entry_points(group=GROUP), key=lambda e: (e.name != DEFAULT_METHOD, e.name)):
        try:
            m = ep.load()
            if not isinstance(m, TrainMethod):
                raise TypeError(f"{ep.value} is a {type(m).__name__}, not an immunav.framework.cli.train.TrainMethod")
        except Exception as exc:  # a broken third-party method must not take the others down
            print(f"immunav: warning: train method {ep.name!r} could not be loaded: {exc}", file=sys.stderr)
            continue
        dist = getattr(ep, "dist", None)
        origin = "built in" if dist is None or dist.name == "immunav" else f"{dist.name} {dist.version}"
        if ep.name in found:
            print(
                f"immunav: warning: train method {ep.name!r} is declared twice; keeping {found[ep.name].origin}",
                file=sys.stderr,
            )
            continue
        found[ep.name] = TrainMethod(
            ep.name, m.help, m.budget_unit, m.output, m.configure, m.handler, origin, dict(m.options), m.budget_max
        )
    return found


def state_path(out: Path) -> Path:
    """Where an unfinished run of ``--out FILE`` keeps its state: ``FILE.state``."""
    return out.with_name(out.name + ".state")


def check_out(out: Path, resume: bool) -> None:
    """``--out`` and its state can be written, and ``--resume`` matches what is there, before anything runs."""
    if not out.name or out.name in (".", ".."):
        raise UsageError(f"--out must name a file, got {str(out)!r}")
    state = state_path(out)
    if out.is_dir() or state.is_dir():
        raise UsageError(f"--out {str(out)!r} is a folder (or its .state is); give a file name")
    for f in (out, state):
        if f.exists() and not f.is_file():  # /dev/full, a FIFO: it would train fully, then fail to write
            raise UsageError(f"--out {str(out)!r}: {str(f)!r} is not a regular file; give a file name")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"--out {str(out)!r}: folder {str(parent)!r} does not exist")
    check_writable(out, "--out")  # a file can be made there (tried: as root, access() says yes to /proc)
    if resume and not state.exists():
        raise UsageError(f"nothing to resume: no {state.name} next to {out}")
    if not resume and state.exists():
        raise UsageError(f"{state} holds an unfinished training: add --resume to go on with it, or remove it")


def _configure(ap: argparse.ArgumentParser) -> None:
    from .options import int_option, seed_number

    methods = train_methods()
    listed = "; ".join(f"{m.name}: {m.help} ({m.origin})" for m in methods.values())
    ap.description = f"Train a mapping or a policy by one of the installed methods. Methods: {listed or '(none)'}."
    ap.add_argument(
        "--method",
        choices=list(methods),
        default=DEFAULT_METHOD if DEFAULT_METHOD in methods else next(iter(methods), None),
        help="the training method (default: %(default)s)",
    )
    ap.add_argument(
        "--method-opt",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="an option of the method (repeatable); "
        + "; ".join(f"{m.name}: {', '.join(m.options) or 'none, its options are flags'}" for m in methods.values()),
    )
    ap.add_argument("--out", type=Path, required=True, metavar="FILE", help="write the result here; " + "; ".join(
        f"{m.name}: {m.output}" for m in methods.values()))  # fmt: skip
    ap.add_argument(
        "--resume", action="store_true", help="go on from FILE.state, the state a killed run left next to --out"
    )
    ap.add_argument(
        "--budget",
        # the largest any installed method takes; the chosen method's own range is checked once it is known
        type=int_option(1, max((m.budget_max for m in methods.values()), default=MAX_COUNT)),
        default=None,
        metavar="N",
        help="how much to train, in the method's unit: "
        + "; ".join(f"{m.name}: {m.budget_unit}" for m in methods.values()),
    )
    ap.add_argument("--seed", type=seed_number, default=0, help="the method's seed (default: 0)")
    ap.add_argument(
        "--holdout-seeds",
        type=int_option(0, MAX_HOLDOUT_SEEDS),
        default=20,
        metavar="N",
        help=f"judge the result on held-out seeds 0..N-1, disjoint from the training seeds (0: skip; at most "
        f"{MAX_HOLDOUT_SEEDS}; default: %(default)s)",
    )
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    owned: dict[str, list[tuple[str, Any, str]]] = {}
    for m in methods.values():
        before = list(ap._actions)
        group = ap.add_argument_group(f"method {m.name}")
        try:
            m.configure(group)
        except (argparse.ArgumentError, ValueError) as exc:  # a flag another method already has
            print(f"immunav: warning: train method {m.name!r}: its flags cannot be added: {exc}", file=sys.stderr)
            continue
        owned[m.name] = [(x.dest, x.default, x.option_strings[0]) for x in ap._actions if x not in before]
    ap.set_defaults(train_methods=methods, method_flags=owned)


def _refuse_foreign_flags(a: argparse.Namespace) -> None:
    """A flag of another method than the chosen one (set to something else than its default) is an error."""
    mine = {dest for dest, _, _ in a.method_flags.get(a.method, [])}
    for name, flags in a.method_flags.items():
        for dest, default, flag in flags:
            if name != a.method and dest not in mine and getattr(a, dest, default) != default:
                raise UsageError(f"{flag} is an option of --method {name}, not of --method {a.method}")


def _train(a: argparse.Namespace) -> int:
    if a.method is None:
        raise UsageError(f"no training method is installed (entry-point group {GROUP!r})")
    if a.method not in a.method_flags:
        raise UsageError(f"train method {a.method!r} could not add its flags (see the warning above)")
    _refuse_foreign_flags(a)
    method = a.train_methods[a.method]
    if a.budget is not None:
        a.budget = bounded_int(a.budget, "--budget:", minimum=1, maximum=method.budget_max)
    from ..plugins.config import parse_options

    options = parse_options(a.method_opt)
    return method.handler(a, options)


COMMAND = Command(
    "train",
    "train a mapping or a policy (--method cma: CMA-ES of the idiotypic mapping; ppo: a policy; plugins)",
    _configure,
    _train,
)
