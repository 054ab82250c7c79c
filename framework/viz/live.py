"""A live view in PyBullet's GUI: debug lines for the laser beams and the recognised door, paced to a clock.

``immunav run --gui [--speed X]`` passes a :class:`LiveView` as ``on_step`` to the runner; the PettingZoo env's
``render_mode="human"`` calls :func:`render_human` from ``render()``, paced by ``metadata["render_fps"]``
(one env step per frame). Without a display, connecting the GUI is the clear
:class:`~immunav.framework.sim.physics.DisplayError` it always was; in a DIRECT client the debug calls are
no-ops, so the pacing can be tested headless with a fake clock (:class:`Pacer` takes ``clock`` and ``sleep``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import pybullet as p

from ..runner.simulation import Simulation
from .frames import door_ends

__all__ = ["Pacer", "LiveView", "render_human"]

_LASER_RGB = [1.0, 0.3, 0.3]
_DOOR_RGB = [0.8, 0.0, 0.65]


class Pacer:
    """Keeps a loop to a clock: :meth:`wait` ``(t)`` sleeps until ``t / speed`` seconds of ``clock`` have passed
    since the first call. A ``t`` below the previous one (a new cycle, a reset) starts the count again.
    A loop that falls behind is not made to catch up by skipping sleeps later: it is simply late."""

    def __init__(
        self,
        speed: float = 1.0,
        *,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not 0 < speed < math.inf:
            raise ValueError(f"speed must be a finite number > 0, got {speed}")
        self.speed = float(speed)
        self._clock, self._sleep = clock, sleep
        self._origin: float | None = None  # clock reading at t = 0
        self._last = -math.inf
        self.slept = 0.0

    def wait(self, t: float) -> float:
        """Sleep until ``t`` (simulated seconds) is due; returns the seconds slept."""
        now = self._clock()
        if self._origin is None or t < self._last:
            self._origin = now - t / self.speed
        self._last = t
        due = self._origin + t / self.speed
        if due <= now:
            self._origin = now - t / self.speed  # late: carry on from here rather than rush to catch up
            return 0.0
        self._sleep(due - now)
        self.slept += due - now
        return due - now


class LiveView:
    """An ``on_step`` observer for a simulation in the PyBullet GUI: the laser fan (``beams_every``-th beam; 0 for
    none) and the recognised door of each robot as debug lines, refreshed every step, then :class:`Pacer`."""

    def __init__(
        self,
        speed: float = 1.0,
        *,
        beams_every: int = 10,
        clock: Callable[[], float] = time.perf_counter,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if beams_every < 0:
            raise ValueError(f"beams_every must be >= 0, got {beams_every}")
        self.pacer = Pacer(speed, clock=clock, sleep=sleep)
        self.beams_every = beams_every
        self._lines: dict[tuple[int, str, int], int] = {}  # (robot, what, k) -> debug item id
        self._client: int | None = None
        self._gui = False
        self.steps = 0

    def __call__(self, sim: Simulation) -> None:
        self.draw(sim)
        self.pacer.wait(sim.time)
        self.steps += 1

    def draw(self, sim: Simulation) -> None:
        """Refresh the debug lines of every robot still in the world (robots that left lose theirs)."""
        cid = sim.world.client
        if cid != self._client:  # a new client: its items are not ours to replace
            self._client, self._lines = cid, {}
            self._gui = p.getConnectionInfo(cid).get("connectionMethod") == p.GUI
            if self._gui:
                _aim_camera(sim, cid)
        gui = self._gui
        if gui:  # replacing many items is several times faster with rendering held off meanwhile
            p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 0, physicsClientId=cid)
        try:
            self._draw(sim, cid)
        finally:
            if gui:
                p.configureDebugVisualizer(p.COV_ENABLE_RENDERING, 1, physicsClientId=cid)

    def _draw(self, sim: Simulation, cid: int) -> None:
        z = sim.config.world.robot.sensor_height
        for i, st in enumerate(sim.world.robots):
            obs = sim.observations[i] if i < len(sim.observations) else None
            if not st.active or obs is None:
                self._clear(cid, i)
                continue
            x, y, yaw = (float(a) for a in st.pose)
            if self.beams_every:
                rd = obs.readings
                for k in range(0, len(rd.laser), self.beams_every):
                    ang, r = yaw + float(rd.laser_angles[k]), float(rd.laser[k])
                    end = [x + r * math.cos(ang), y + r * math.sin(ang), z]
                    self._line(cid, (i, "laser", k), [x, y, z], end, _LASER_RGB)
            if obs.door is not None:
                (ax, ay), (bx, by) = door_ends(obs.door, st.pose, obs.odom)
                self._line(cid, (i, "door", 0), [ax, ay, z], [bx, by, z], _DOOR_RGB, width=4.0)
            else:
                self._line(cid, (i, "door", 0), [x, y, z], [x, y, z], _DOOR_RGB)  # hidden: zero length

    def _line(
        self, cid: int, key: tuple[int, str, int], a: list[float], b: list[float], rgb: list[float], width: float = 1.5
    ) -> None:
        old = self._lines.get(key, -1)
        kwargs: dict[str, Any] = {"lineColorRGB": rgb, "lineWidth": width, "physicsClientId": cid}
        if old >= 0:
            kwargs["replaceItemUniqueId"] = old
        self._lines[key] = p.addUserDebugLine(a, b, **kwargs)

    def _clear(self, cid: int, robot: int) -> None:
        for key in [k for k in self._lines if k[0] == robot]:
            item = self._lines.pop(key)
            if item >= 0:
                p.removeUserDebugItem(item, physicsClientId=cid)


def _aim_camera(sim: Simulation, cid: int) -> None:
    """Look down on the whole arena (a GUI client)."""
    if sim.arena is None:
        return
    b = sim.arena.bounds
    span = max(b.xmax - b.xmin, b.ymax - b.ymin)
    p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
    p.resetDebugVisualizerCamera(
        span * 1.1, 0, -89.0, [(b.xmin + b.xmax) / 2, (b.ymin + b.ymax) / 2, 0], physicsClientId=cid
    )


def render_human(env: Any, *, clock: Callable[[], float] | None = None, sleep: Callable[[float], None] | None = None):
    """``render()`` of an env in ``render_mode="human"``: refresh its debug lines and wait so that steps come
    ``env.metadata["render_fps"]`` per second (read at every call). ``clock``/``sleep`` replace the real ones
    (tests) on the first call."""
    view = env.__dict__.get("_live_view")
    if view is None:
        view = env.__dict__["_live_view"] = LiveView(
            clock=clock or time.perf_counter, sleep=sleep or time.sleep, beams_every=10
        )
    sim = env.sim
    fps = float(env.metadata["render_fps"])
    if not fps > 0:
        raise ValueError(f"metadata['render_fps'] must be > 0, got {fps}")
    view.draw(sim)
    view.pacer.wait(sim.time / sim.config.world.control_dt / fps)  # one frame per step, fps frames per second
    view.steps += 1
