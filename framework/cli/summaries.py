"""A command's one-line help read from its module's source, without importing the module.

``immunav --help`` lists every installed command with its one-line help. Importing each command's module to
get it costs most of the help's time (the modules import numpy and the simulation), so the help is read from
the source instead: the entry point ``pkg.mod:COMMAND`` names a module whose last top-level assignment to
``COMMAND`` is ``Command("name", "one-line help", ...)`` (or ``help="..."``) with the help a string literal.
Anything else (no source file, another form, a help that is not a literal) gives None, and the caller imports
the module as before. Finding the file imports no package that is not imported yet (each level is looked up
in its parent's search path), and the source is only parsed, never run.
"""

from __future__ import annotations

import ast
import importlib.machinery
import importlib.util
import sys
from pathlib import Path

__all__ = ["static_help", "source_file"]

MAX_SOURCE_BYTES = 2_000_000  # a command module larger than this is imported instead of parsed


def source_file(module: str) -> Path | None:
    """The ``.py`` file of ``module``, found without importing any package of it that is not imported yet."""
    parts = module.split(".")
    k = 1
    while k < len(parts) and ".".join(parts[:k]) in sys.modules:
        k += 1
    try:
        spec = importlib.util.find_spec(".".join(parts[:k]))  # its parent is imported: this imports nothing
        for j in range(k, len(parts)):
            locations = spec.submodule_search_locations if spec is not None else None
            if not locations:
                return None
            spec = importlib.machinery.PathFinder.find_spec(".".join(parts[: j + 1]), list(locations))
    except (ImportError, ValueError, AttributeError):
        return None
    origin = spec.origin if spec is not None else None
    return Path(origin) if origin and origin.endswith(".py") else None


def _help_of(call: ast.expr) -> str | None:
    """The help of ``Command(name, help, ...)`` / ``Command(..., help=...)`` if it is a string literal."""
    if not isinstance(call, ast.Call):
        return None
    func = call.func
    if not (isinstance(func, ast.Name) and func.id == "Command") and not (
        isinstance(func, ast.Attribute) and func.attr == "Command"
    ):
        return None
    node: ast.expr | None = call.args[1] if len(call.args) >= 2 else None
    if node is None:
        node = next((kw.value for kw in call.keywords if kw.arg == "help"), None)
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    return None


def static_help(value: str) -> str | None:
    """The one-line help of the command an entry point's ``value`` (``"pkg.mod:COMMAND"``) names, read from
    the module's source; None when it cannot be read that way (see the module's docstring)."""
    module, _, attr = value.partition(":")
    attr = attr.strip()
    if not attr or "." in attr:
        return None
    path = source_file(module.strip())
    if path is None:
        return None
    try:
        if path.stat().st_size > MAX_SOURCE_BYTES:
            return None
        tree = ast.parse(path.read_bytes(), filename=str(path))
    except (OSError, SyntaxError, ValueError):
        return None
    found: str | None = None
    for node in tree.body:  # the last top-level binding of ``attr`` is what the module exports
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == attr for t in node.targets):
            found = _help_of(node.value)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.target.id == attr:
            found = _help_of(node.value) if node.value is not None else None
        elif _binds(node, attr):
            found = None  # bound some other way (an import, a function, a loop): import the module
    return found


def _binds(node: ast.stmt, attr: str) -> bool:
    """Whether a top-level statement other than a plain assignment binds ``attr``."""
    if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return node.name == attr
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        return any((a.asname or a.name.split(".")[0]) == attr or a.name == "*" for a in node.names)
    if isinstance(node, (ast.Assign, ast.AugAssign, ast.For, ast.With, ast.If, ast.Try, ast.While)):
        return any(isinstance(n, ast.Name) and n.id == attr and isinstance(n.ctx, ast.Store) for n in ast.walk(node))
    return False
