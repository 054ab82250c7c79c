"""The live view's pacing, headless: a fake clock stands in for the wall clock, DIRECT for the GUI."""

from __future__ import annotations

import pytest

from immunav.framework import SimConfig, WorldConfig, arbiters, parallel_env, run_cycles, scenarios
from immunav.framework.viz import LiveView, Pacer, render_human


class FakeClock:
    """A wall clock that moves only when the code under test sleeps or 'works'."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        assert s > 0
        self.sleeps.append(s)
        self.now += s


@pytest.mark.parametrize("speed", [1.0, 2.0, 0.5])
def test_the_pacer_keeps_simulated_time_to_the_wall_clock_at_a_speed(speed) -> None:
    clock = FakeClock()
    pacer = Pacer(speed, clock=clock, sleep=clock.sleep)
    start = clock.now
    for k in range(31):  # a control step every 0.1 s, 20 ms of work each
        pacer.wait(k * 0.1)
        assert clock.now - start == pytest.approx(k * 0.1 / speed)  # step k shown at k·0.1/speed s
        clock.now += 0.02
    assert pacer.slept == pytest.approx(30 * (0.1 / speed - 0.02))  # the rest of each period is slept


def test_a_late_loop_is_not_rushed_and_a_new_cycle_restarts_the_count() -> None:
    clock = FakeClock()
    pacer = Pacer(1.0, clock=clock, sleep=clock.sleep)
    for k in range(5):  # 0.3 s of work per 0.1 s step: always late, never sleeps
        assert pacer.wait(k * 0.1) == 0.0
        clock.now += 0.3
    clock.now += 0.01
    assert pacer.wait(0.5) == 0.0  # still no sleep to "catch up" with, nor a burst of zero-length steps later
    assert pacer.wait(0.6) == pytest.approx(0.1)
    assert pacer.wait(0.0) == 0.0  # t went back: a new cycle starts the count from now
    assert pacer.wait(0.1) == pytest.approx(0.1)


def test_a_live_view_paces_a_run_headless() -> None:
    clock = FakeClock()
    view = LiveView(4.0, clock=clock, sleep=clock.sleep)
    cfg = SimConfig(world=WorldConfig(motion="kinematic"), time_limit=2.0, cycles=2)
    start = clock.now
    res = run_cycles(scenarios().create("one-door-v0"), arbiters().create("random"), 0, cfg, on_step=view)
    assert res.metrics.cycles == 2 and view.steps == 2 * 21  # each cycle: placed, then 20 steps
    assert clock.now - start == pytest.approx(2 * 2.0 / 4.0)  # each cycle's 2 s shown in 0.5 s


def test_render_human_paces_an_env_by_its_render_fps() -> None:
    clock = FakeClock()
    env = parallel_env(n_robots=2, render_mode="rgb_array", motion="kinematic")
    env.metadata = {**env.metadata, "render_fps": 20}  # this env only
    env.reset(seed=0)
    render_human(env, clock=clock, sleep=clock.sleep)
    start = clock.now
    for _ in range(10):
        env.step({a: 3 for a in env.agents})
        render_human(env)
    env.close()
    assert clock.now - start == pytest.approx(10 / 20)


def test_speed_must_be_positive() -> None:
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="speed"):
            Pacer(bad)
