"""PyBullet without its banner: the C extension writes "pybullet build time: ..." to the process's standard
streams when it is imported (to stderr in the wheels of PyPI), which no command of ours should show.

:mod:`immunav.framework.sim` imports this module first, so every later ``import pybullet`` (the module is cached)
is silent; scripts that use PyBullet directly import it from here.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from types import ModuleType

__all__ = ["pybullet"]


def _import_quietly() -> ModuleType:
    """``import pybullet`` with file descriptors 1 and 2 pointed at /dev/null (the C level, where the banner is
    written), flushing C's buffers before they are put back."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    saved: list[tuple[int, int]] = []
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
    except OSError:
        devnull = -1
    try:
        if devnull >= 0:
            for fd in (1, 2):
                try:
                    saved.append((fd, os.dup(fd)))
                    os.dup2(devnull, fd)
                except OSError:  # a closed descriptor: nothing to hide there
                    continue
        import pybullet

        with contextlib.suppress(Exception):  # C stdio may hold the banner in a buffer
            ctypes.CDLL(None).fflush(None)
        return pybullet
    finally:
        for fd, copy in saved:
            os.dup2(copy, fd)
            os.close(copy)
        if devnull >= 0:
            os.close(devnull)


pybullet = _import_quietly()
