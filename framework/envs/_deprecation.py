"""Deprecated names that still work: each warns once per process (``DeprecationWarning``), then keeps quiet."""

from __future__ import annotations

import warnings

__all__ = ["warn_once"]

_warned: set[str] = set()


def warn_once(key: str, message: str, stacklevel: int = 3) -> None:
    """Warn ``message`` as a ``DeprecationWarning`` the first time ``key`` is used in this process."""
    if key in _warned:
        return
    _warned.add(key)
    warnings.warn(message, DeprecationWarning, stacklevel=stacklevel)
