"""Headless always: PyBullet runs in DIRECT mode everywhere; matplotlib (when used) draws with Agg."""

import os

os.environ.setdefault("MPLBACKEND", "Agg")
