"""Register the env ids with Gymnasium and PettingZoo without importing either on ``import immunav.framework``;
keep the deprecated module paths importable.

Gymnasium ≥ 1.0 and PettingZoo load no plugins, so the ids must be put in their registries by us; importing
the two libraries costs more than the rest of the framework's import. So: a library already imported gets the
ids at once; otherwise a finder on ``sys.meta_path`` waits for its import, lets the library's own loader run,
then registers (and removes itself). ``gymnasium.make("immunav/OneDoor-v0")`` after ``import immunav.framework``
therefore works whichever is imported first. A failure is logged, never raised into the user's import.

The deprecated paths of :data:`DEPRECATED_PATHS` (``immunav.framework.pz_env`` …) are found by another finder
that hands back the module at the new path, warning once: the tree keeps no legacy files.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import logging
import sys
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

__all__ = ["register_ids_when_imported", "DEPRECATED_PATHS"]

log = logging.getLogger(__name__)

_LIBRARIES = ("gymnasium", "pettingzoo")
DEPRECATED_PATHS = {
    "immunav.framework.pz_env": "immunav.framework.envs.pz_env",
    "immunav.framework.gym_wrapper": "immunav.framework.envs.gym_wrapper",
    "immunav.framework.cli.fuzzing": "immunav.framework.testing.fuzzing",
    "immunav.framework.cli.fuzz_loaders": "immunav.framework.testing.fuzz_loaders",
}


def _register(library: str) -> None:
    try:
        from . import registration

        if library == "gymnasium":
            registration.register_gymnasium(registration.env_ids())
        else:
            registration.register_pettingzoo(registration.env_ids())
    except Exception as exc:  # a broken third-party distribution must not make the library unimportable
        log.warning("could not register the %s ids: %s: %s", library, type(exc).__name__, exc)


class _Loader(importlib.abc.Loader):
    """The library's own loader, then the registration."""

    def __init__(self, inner: importlib.abc.Loader, after: Callable[[], None]) -> None:
        self.inner, self.after = inner, after

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self.inner.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self.inner.exec_module(module)
        self.after()

    def __getattr__(self, name: str) -> Any:  # get_resource_reader, is_package, ... as the inner loader's
        return getattr(self.inner, name)


class _Finder(importlib.abc.MetaPathFinder):
    """Waits for the import of one library, once."""

    def __init__(self, library: str) -> None:
        self.library = library

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != self.library:
            return None
        sys.meta_path.remove(self)
        spec = None
        for finder in list(sys.meta_path):  # whoever would have found it without us
            find = getattr(finder, "find_spec", None)
            spec = find(fullname, path, target) if find is not None else None
            if spec is not None:
                break
        if spec is None or spec.loader is None:
            return spec
        spec.loader = _Loader(spec.loader, lambda: _register(self.library))
        return spec


class _AliasLoader(importlib.abc.Loader):
    """Loads a deprecated path as the module at its new path (the same module object), warning once."""

    def __init__(self, old: str, new: str) -> None:
        self.old, self.new = old, new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        from ._deprecation import warn_once

        warn_once(self.old, f"{self.old} is deprecated: import {self.new} (the same names)", stacklevel=8)
        return importlib.import_module(self.new)

    def exec_module(self, module: ModuleType) -> None:
        """Nothing: the module at the new path is already executed."""


class _DeprecatedPaths(importlib.abc.MetaPathFinder):
    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        new = DEPRECATED_PATHS.get(fullname)
        return None if new is None else importlib.machinery.ModuleSpec(fullname, _AliasLoader(fullname, new))


def register_ids_when_imported() -> None:
    """Register now in each library already imported; hook the import of the others (and the deprecated
    module paths)."""
    if not any(isinstance(f, _DeprecatedPaths) for f in sys.meta_path):
        sys.meta_path.append(_DeprecatedPaths())
    for lib in _LIBRARIES:
        if lib in sys.modules:
            _register(lib)
        elif not any(isinstance(f, _Finder) and f.library == lib for f in sys.meta_path):
            sys.meta_path.insert(0, _Finder(lib))
