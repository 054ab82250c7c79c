"""Built-in scenario plugins, registered through the ``immunav.scenarios`` entry points."""

from __future__ import annotations

__all__: list[str] = []
