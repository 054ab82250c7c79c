"""Register the env ids with Gymnasium and PettingZoo without importing either on ``import immunav.framework``.

Gymnasium ≥ 1.0 and PettingZoo load no plugins, so the ids must be put in their registries by us; importing
the two libraries costs more than the rest of the framework's import. So: a library already imported gets the
ids at once; otherwise a finder on ``sys.meta_path`` waits for its import, lets the library's own loader run,
then registers (and removes itself). ``gymnasium.make("immunav/OneDoor-v0")`` after ``import immunav.framework``
therefore works whichever is imported first. A failure is logged, never raised into the user's import.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import logging
import sys
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

__all__ = ["register_ids_when_imported"]

log = logging.getLogger(__name__)

_LIBRARIES = ("gymnasium", "pettingzoo")


def _register(library: str) -> None:
    try:
        from .envs import registration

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


def register_ids_when_imported() -> None:
    """Register now in each library already imported; hook the import of the others."""
    for lib in _LIBRARIES:
        if lib in sys.modules:
            _register(lib)
        elif not any(isinstance(f, _Finder) and f.library == lib for f in sys.meta_path):
            sys.meta_path.insert(0, _Finder(lib))
