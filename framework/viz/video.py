"""Videos of episodes and runs of cycles: GIF (imageio with Pillow) or MP4 (imageio's ffmpeg plugin).

    from immunav.framework import arbiters, scenarios
    from immunav.framework.viz import record_video
    record_video(scenarios().create("one-door-v0"), arbiters().create("idiotypic"), 0, "episode.mp4")

:class:`VideoRecorder` is the piece that does it: an ``on_step`` observer for :func:`~.episode.run_cycles`
that draws a :mod:`frame <.frames>` each time the video's clock is due and streams it to the file, so a long
run never holds its frames in memory. The video shows ``speed`` simulated seconds per second at ``fps`` frames
per second: a frame every ``speed / fps`` simulated seconds, taken at the control step that reaches it (a frame
is repeated when the video asks for more frames than there are control steps; a GIF merges repeated frames into
one longer frame). A cycle of T simulated seconds therefore has ``floor(T · fps / speed) + 1`` frames, its first
at t = 0. An MP4 is streamed to ffmpeg as it is drawn; a GIF is written at the end, its frames kept until then
(one byte a pixel), so record long runs as MP4.

For the PettingZoo env, collect ``env.render()`` frames (``render_mode="rgb_array"``) and :func:`write_video`
them, or draw this module's frames of ``env.sim`` with a :class:`~.frames.FrameDrawer`.
"""

from __future__ import annotations

import importlib.util
import math
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from ..errors import DataError
from ..plugins.arbiter import Arbiter
from ..plugins.scenario import Scenario
from ..runner.episode import RunResult, run_cycles
from ..runner.simulation import SimConfig, Simulation
from .frames import FrameDrawer

__all__ = ["VideoRecorder", "VideoError", "record_video", "write_video", "VIDEO_SUFFIXES"]

VIDEO_SUFFIXES = (".gif", ".mp4")


class VideoError(DataError, ValueError):
    """A video that cannot be written as asked (suffix, size, a missing plugin); the message says what is allowed."""


def _check(path: Path, size: tuple[int, int], fps: float) -> None:
    if path.suffix.lower() not in VIDEO_SUFFIXES:
        raise VideoError(f"a video file must end in .gif or .mp4, got {path.name!r}")
    if not 0 < fps <= 60 or not math.isfinite(fps):
        raise VideoError(f"fps must be a number in (0, 60], got {fps}")
    if path.suffix.lower() == ".mp4":
        if importlib.util.find_spec("imageio_ffmpeg") is None:
            raise VideoError("MP4 needs imageio's ffmpeg plugin: pip install 'immunav[video]' (or record a .gif)")
        if size[0] % 2 or size[1] % 2:
            raise VideoError(f"an MP4's width and height must be even (H.264, yuv420p), got {size[0]} x {size[1]}")


def _check_writable(path: Path) -> None:
    """Make the folder and try a file in it, so a path that cannot be written fails before anything runs."""
    import tempfile

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".immunav-", suffix=path.suffix):
            pass
    except OSError as exc:
        raise VideoError(f"cannot write a video in {str(path.parent)!r}: {exc.strerror or exc}") from None
    if path.is_dir():
        raise VideoError(f"{str(path)!r} is a folder")


def _writer(path: Path, fps: float) -> Any:
    import imageio.v2 as iio

    if path.suffix.lower() == ".mp4":
        # macro_block_size=2: keep the size asked for (even), rather than imageio's default rounding up to 16
        return iio.get_writer(
            path,
            fps=fps,
            codec="libx264",
            quality=6,
            macro_block_size=2,
            pixelformat="yuv420p",
            ffmpeg_params=["-preset", "veryfast"],  # flat drawings: a slow preset buys little
        )
    return iio.get_writer(path, mode="I", duration=1000.0 / fps, loop=0)


class _GifFrames:
    """A GIF of palette frames, written when closed (Pillow writes a GIF at once): the frames wait in memory,
    one byte a pixel (0.23 MB a 480 × 480 frame), so a long run is better recorded as MP4, which streams."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.duration = path, 1000.0 / fps
        self.frames: list[Any] = []

    def append(self, image: Any) -> None:
        self.frames.append(image)

    def close(self) -> None:
        if self.frames:
            first, *rest = self.frames
            first.save(self.path, save_all=True, append_images=rest, duration=self.duration, loop=0)
            self.frames = []


class VideoRecorder:
    """Draws frames of a simulation as it runs and writes them to ``path`` (.gif or .mp4).

    Pass it as ``on_step`` to :func:`~.episode.run_episode` / :func:`~.episode.run_cycles` and close it (or
    use it as a context manager) when the run is over. ``size`` is (width, height) in pixels; ``laser`` draws
    the laser fan; ``speed`` is simulated seconds per video second.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        fps: float = 10.0,
        size: tuple[int, int] = (480, 480),
        laser: bool = True,
        speed: float = 1.0,
    ) -> None:
        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        _check(self.path, self.size, fps)
        _check_writable(self.path)
        if not 0 < speed < math.inf:
            raise VideoError(f"speed must be a finite number > 0, got {speed}")
        self.fps, self.laser, self.speed = float(fps), laser, float(speed)
        self.frames = 0
        self._writer: Any = None
        self._drawer: FrameDrawer | None = None
        self._cycle: tuple[int | None, int] | None = None
        self._next = 0  # index of the next frame due in this cycle

    def __call__(self, sim: Simulation) -> None:
        assert sim.arena is not None
        if self._drawer is None or self._drawer.arena is not sim.arena:
            self._drawer = FrameDrawer(sim.arena, self.size, laser=self.laser)
        key = (sim.seed, sim.cycle)
        if key != self._cycle:
            self._cycle, self._next = key, 0
        frame = None
        step = self.speed / self.fps
        while self._next * step <= sim.time + 1e-9:
            if frame is None:
                frame = self._drawer.draw_image(sim, f"seed {sim.seed}")
            self._append(frame)
            self._next += 1

    def _append(self, frame: Any) -> None:
        if self._writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            gif = self.path.suffix.lower() == ".gif"
            self._writer = _GifFrames(self.path, self.fps) if gif else _writer(self.path, self.fps)
        if isinstance(self._writer, _GifFrames):
            self._writer.append(frame)
        else:
            self._writer.append_data(np.asarray(frame.convert("RGB")))
        self.frames += 1

    def close(self) -> None:
        """Finish the file; safe to call twice. A recorder that drew nothing writes nothing."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def record_video(
    scenario: Scenario,
    arbiters: Arbiter | Sequence[Arbiter],
    seed: int,
    path: str | Path,
    config: SimConfig | None = None,
    *,
    fps: float = 10.0,
    size: tuple[int, int] = (480, 480),
    laser: bool = True,
    speed: float = 1.0,
    sim: Simulation | None = None,
) -> RunResult:
    """Run ``scenario`` from ``seed`` (a run of ``config``'s cycles, one by default) and write its video to
    ``path``; returns the run's result as :func:`~.episode.run_cycles` does."""
    with VideoRecorder(path, fps=fps, size=size, laser=laser, speed=speed) as rec:
        return run_cycles(scenario, arbiters, seed, config, sim=sim, on_step=rec)


def write_video(frames: Iterable[np.ndarray], path: str | Path, fps: float = 10.0) -> int:
    """Write RGB frames (each (height, width, 3) uint8, all one size) to ``path`` (.gif or .mp4); returns how
    many were written. For ``env.render()`` frames of the PettingZoo env, ``fps=env.metadata["render_fps"]``."""
    path = Path(path)
    writer = None
    n = 0
    try:
        for frame in frames:
            frame = np.asarray(frame, dtype=np.uint8)
            if frame.ndim != 3 or frame.shape[2] not in (3, 4):
                raise VideoError(f"frames must be (height, width, 3) RGB arrays, got shape {frame.shape}")
            if writer is None:
                _check(path, (frame.shape[1], frame.shape[0]), fps)
                path.parent.mkdir(parents=True, exist_ok=True)
                writer = _writer(path, fps)
            writer.append_data(frame[:, :, :3])
            n += 1
    finally:
        if writer is not None:
            writer.close()
    return n
