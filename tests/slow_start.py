"""A task whose module takes 2.5 s to import, as a worker spawning on a busy machine may take to be ready."""

from __future__ import annotations

import time

time.sleep(2.5)


def quick(v: int) -> int:
    return 2 * v
