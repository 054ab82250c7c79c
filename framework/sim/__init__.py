"""The physical world (layer 1). PyBullet is imported here first, without its banner (:mod:`.quiet`)."""

from .quiet import pybullet as _pybullet  # noqa: F401  - before any module of this package imports it
