"""Headless always: PyBullet runs in DIRECT mode everywhere; matplotlib (when used) draws with Agg.

Every test gets a Ray temporary folder of its own (``RAY_TMPDIR``, inherited by the commands it starts): Ray
keeps the address of the last cluster started on a machine in that folder, and a ``ray.init()`` with no
address joins whatever cluster it finds there, so two tests running at once (``pytest -n 2``), or a test and
a cluster of the user's, would otherwise join each other's. The folder's path is short: Ray puts Unix
sockets in it, whose paths may not exceed ~107 characters.
"""

import os
import shutil
import tempfile

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture(autouse=True)
def _own_ray_folder(monkeypatch):
    folder = tempfile.mkdtemp(prefix="ray-", dir="/tmp" if os.path.isdir("/tmp") else None)
    monkeypatch.setenv("RAY_TMPDIR", folder)
    yield
    shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """Tests that share a module- or session-scoped fixture run in one xdist worker (``--dist loadgroup``), so
    that fixture is built once, not once in each worker (a bench's results database, a fresh interpreter's
    registry: ~2 s each). A test that names its own ``xdist_group`` keeps it."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None or item.get_closest_marker("xdist_group") is not None:
            continue
        chains = map(info.name2fixturedefs.get, info.names_closure)  # each name's definitions, the one used last
        shared = any(d and d[-1].scope in ("module", "session") and d[-1].baseid.startswith("tests") for d in chains)
        if shared:
            item.add_marker(pytest.mark.xdist_group(f"shared-fixture:{item.module.__name__}"))
