"""Cold-start times a user meets: ``immunav --help``, ``import immunav.framework`` and the first
``gymnasium.make(...).reset()`` in a fresh interpreter, on a warm numba cache.

Each figure is the wall time of a fresh subprocess (``--help``) or the time measured inside one (the import, the
first make), the *minimum* over ``--repeats`` runs: on a shared machine other work only ever adds time, so the
minimum is the best estimate of the cost itself. A first make is run once before timing so the kernel cache is
warm (what a user sees from the second session on). Targets: ``help_s`` and ``import_s`` <= 0.4 s.

    python benchmarks/startup.py [--repeats 5] [--json]

``--json`` prints one JSON object: ``help_s``, ``import_s``, ``first_make_s``, ``repeats``, ``target_s``, and
``modules`` (whether numba, networkx, gymnasium, pettingzoo were imported by ``import immunav.framework``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from typing import Any

TARGET_S = 0.4
HEAVY = ("numba", "networkx", "gymnasium", "pettingzoo")

_IMPORT = (
    "import time, sys; t = time.perf_counter(); import immunav.framework; "
    "print(time.perf_counter() - t); print(','.join(m for m in {heavy!r} if m in sys.modules))"
)
_MAKE = (
    "import time; t = time.perf_counter(); import gymnasium, immunav.framework; "
    "e = gymnasium.make('immunav/OneDoor-v0'); e.reset(seed=0); e.step(e.action_space.sample()); "
    "print(time.perf_counter() - t); e.close()"
)


def _python(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
    return out.stdout.split("\n")


def _help_s() -> float:
    exe = shutil.which("immunav", path=os.path.dirname(sys.executable)) or shutil.which("immunav")
    cmd = [exe, "--help"] if exe else [sys.executable, "-m", "immunav.framework.cli", "--help"]
    t0 = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=True, timeout=600)
    return time.perf_counter() - t0


def run(repeats: int = 5) -> dict[str, Any]:
    """The three figures (seconds, minimum over ``repeats``) and which heavy modules the import pulled in."""
    if not 1 <= repeats <= 100:
        raise ValueError(f"repeats must be 1..100, got {repeats}")
    _python(_MAKE)  # warms numba's cache (compiles on a new install)
    helps, imports, makes, loaded = [], [], [], ""
    for _ in range(repeats):
        helps.append(_help_s())
        lines = _python(_IMPORT.format(heavy=HEAVY))
        imports.append(float(lines[0]))
        loaded = lines[1]
        makes.append(float(_python(_MAKE)[0]))
    return {
        "help_s": round(min(helps), 3),
        "import_s": round(min(imports), 3),
        "first_make_s": round(min(makes), 3),
        "repeats": repeats,
        "target_s": TARGET_S,
        "modules": {m: m in loaded.split(",") for m in HEAVY},
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="fresh interpreters per figure (default: 5)")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    a = ap.parse_args(argv)
    if not 1 <= a.repeats <= 100:
        ap.error(f"--repeats must be 1..100, got {a.repeats}")
    res = run(a.repeats)
    if a.json:
        print(json.dumps(res))
        return 0
    verdict = {k: "met" if res[k] <= TARGET_S else "NOT met" for k in ("help_s", "import_s")}
    print(f"{'figure':<34}{'seconds':>9}  target")
    print(f"{'immunav --help':<34}{res['help_s']:>9.3f}  <= {TARGET_S} s: {verdict['help_s']}")
    print(f"{'import immunav.framework':<34}{res['import_s']:>9.3f}  <= {TARGET_S} s: {verdict['import_s']}")
    print(f"{'first make + reset + step (warm)':<34}{res['first_make_s']:>9.3f}")
    print(
        f"minimum of {res['repeats']} fresh interpreters each; heavy modules on import: "
        f"{[m for m, on in res['modules'].items() if on] or 'none'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
