"""Built-in scenario plugins, registered through the ``immunav.scenarios`` entry points."""

from __future__ import annotations

import immunav.framework  # noqa: F401 - every plugin needs it; importing it registers the Gymnasium/PettingZoo ids

__all__: list[str] = []
