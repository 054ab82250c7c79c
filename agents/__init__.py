"""Built-in arbiter plugins, registered through the ``immunav.arbiters`` entry points."""

from __future__ import annotations

__all__: list[str] = []
