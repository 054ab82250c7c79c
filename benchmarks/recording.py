"""What a recording costs: a 30 s episode run plain, recorded as GIF and as MP4 (``immunav run --record``).

One robot in ``one-door-v0`` with wheel dynamics and the ``random`` arbiter (it does not pass in 30 s, so every
repeat simulates exactly 30 s), 480 × 480 frames at 10 fps with the laser fan: 301 frames. Each figure is the
median wall time of ``--repeats`` runs, measured side by side in one process (the numba kernels compiled first).

    python benchmarks/recording.py [--repeats 3] [--seconds 30] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

from immunav.framework import Protocol, SimConfig, arbiters, run_cycles, scenarios
from immunav.framework.batch import progress_bar
from immunav.framework.batch.summary import markdown_table
from immunav.framework.viz import VideoRecorder


def _once(seconds: float, path: Path | None, fps: float, size: tuple[int, int]) -> tuple[float, int]:
    scen, arb = scenarios().create("one-door-v0"), arbiters().create("random")
    cfg = SimConfig(protocol=Protocol(time_limit=seconds))
    t0 = time.perf_counter()
    if path is None:
        res = run_cycles(scen, arb, 0, cfg)
        frames = 0
    else:
        with VideoRecorder(path, fps=fps, size=size) as rec:
            res = run_cycles(scen, arb, 0, cfg, on_step=rec)
        frames = rec.frames
    wall = time.perf_counter() - t0
    if res.metrics.time_s != seconds:
        raise RuntimeError(f"the episode lasted {res.metrics.time_s} s, not {seconds} s")
    return wall, frames


def run(
    repeats: int = 3, seconds: float = 30.0, fps: float = 10.0, size: tuple[int, int] = (480, 480), progress=False
) -> dict:
    """Median wall seconds of the plain episode and of its GIF and MP4 recordings."""
    _once(1.0, None, fps, size)  # warm-up: compiles (or loads) the numba kernels
    out: dict = {"seconds": seconds, "fps": fps, "size": list(size), "repeats": repeats, "rows": []}
    bar = progress_bar(3 * repeats, "recording", enabled=progress, unit="run")
    with tempfile.TemporaryDirectory() as tmp:
        for what in ("plain", "gif", "mp4"):
            walls, frames, sizes = [], 0, []
            for k in range(repeats):
                path = None if what == "plain" else Path(tmp) / f"r{k}.{what}"
                w, frames = _once(seconds, path, fps, size)
                walls.append(w)
                if path is not None:
                    sizes.append(path.stat().st_size)
                bar.update(1)
            out["rows"].append(
                {
                    "what": what,
                    "wall_s": round(statistics.median(walls), 2),
                    "frames": frames,
                    "file_mb": round(statistics.median(sizes) / 1e6, 2) if sizes else None,
                }
            )
    bar.close()
    return out


def format_result(res: dict) -> str:
    head = ["", "wall time (median)", "frames", "file"]
    names = {"plain": "episode, not recorded", "gif": "recorded as GIF", "mp4": "recorded as MP4"}
    body = [
        [
            names[r["what"]],
            f"{r['wall_s']:.2f} s",
            str(r["frames"] or "-"),
            "-" if r["file_mb"] is None else f"{r['file_mb']} MB",
        ]
        for r in res["rows"]
    ]
    w, h = res["size"]
    return (
        f"a {res['seconds']:.0f} s episode (one-door-v0, random arbiter, wheel dynamics), {w} x {h} at "
        f"{res['fps']:g} fps with the laser fan, median of {res['repeats']}\n" + markdown_table(head, body)
    )


def _main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    if a.repeats < 1 or not a.seconds > 0:
        ap.error("need --repeats >= 1 and --seconds > 0")
    res = run(a.repeats, a.seconds, progress=not a.json)  # a bar on a terminal only
    print(json.dumps(res) if a.json else format_result(res))


if __name__ == "__main__":
    _main()
