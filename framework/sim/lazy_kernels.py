"""The compiled kernels (:mod:`.kernels`, and :mod:`.arena_kernels` built on them) loaded on first use, and their
first compilation announced.

Importing :mod:`.kernels` imports numba (about half a second) and the first *call* of each kernel on a machine
compiles it (tens of seconds in all; then numba's on-disk cache makes it a few milliseconds). Modules that run
kernels hold ``kernels`` from here and call ``kernels.name(...)``: numba is imported when a simulation first
needs it, not when ``immunav.framework`` (or the CLI's ``--help``) is imported.

When a kernel is about to be compiled because the cache has no machine code for it (a new install, a changed
numba or CPU), a warning says so, once, with where the cache is; each kernel's compile time is logged at INFO.
After the first call the attribute is numba's own dispatcher: no wrapper stays on the hot path.
"""

from __future__ import annotations

import logging
import time
from typing import Any

__all__ = ["kernels"]

log = logging.getLogger(__name__)


def _cached(dispatcher: Any) -> bool:
    """Whether numba's disk cache holds machine code for ``dispatcher`` (True when that cannot be told)."""
    try:
        return bool(dispatcher._cache._cache_file._load_index())
    except Exception:  # numba's internals moved: stay quiet rather than cry wolf
        return True


class _Kernels:
    """Attribute access to :mod:`.kernels`; the module is imported on the first access."""

    _announced = False

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        from . import kernels as module

        if not hasattr(module, name):  # many one-robot arenas at once: built on kernels, so a module of its own
            from . import arena_kernels as module  # type: ignore[no-redef]
        value = getattr(module, name)
        if hasattr(value, "py_func") and not _cached(value):
            value = self._announcing(name, value)
        else:
            setattr(self, name, value)  # later lookups are plain attribute reads
        return value

    def _announcing(self, name: str, dispatcher: Any) -> Any:
        def first_call(*args: Any, **kwargs: Any) -> Any:
            if not _Kernels._announced:
                _Kernels._announced = True
                log.warning(
                    "immunav: compiling the simulation's kernels for this machine (once; up to a minute in all, "
                    "then cached in %s)",
                    getattr(dispatcher._cache, "_cache_path", "numba's cache"),
                )
            t0 = time.perf_counter()
            out = dispatcher(*args, **kwargs)
            log.info("compiled kernel %s in %.1f s", name, time.perf_counter() - t0)
            setattr(self, name, dispatcher)
            return out

        return first_call


kernels = _Kernels()
