"""Recordings: frames drawn where the world is, GIF/MP4 files with the frames and size asked for."""

from __future__ import annotations

import math
from dataclasses import replace

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from immunav.framework import SimConfig, Simulation, TrackedDoor, WorldConfig, arbiters, parallel_env, scenarios
from immunav.framework.cli import main
from immunav.framework.viz import VideoError, VideoRecorder, door_ends, draw_frame, record_video, write_video
from immunav.framework.viz.frames import ROBOT_COLOURS, FrameDrawer

KIN = SimConfig(world=WorldConfig(motion="kinematic"))


def _frames(path) -> tuple[int, tuple[int, ...]]:
    if path.suffix == ".gif":
        shape = iio.improps(path).shape
        return shape[0], shape[1:]
    r = iio2.get_reader(path)
    n = r.count_frames()
    first = r.get_data(0)
    r.close()
    return n, first.shape


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_a_recording_has_a_frame_every_speed_over_fps_seconds_at_the_size_asked(tmp_path, suffix) -> None:
    cfg = replace(KIN, time_limit=2.0)  # the random arbiter cannot pass in 2 s: the cycle lasts exactly 2 s
    path = tmp_path / f"ep{suffix}"
    res = record_video(
        scenarios().create("one-door-v0"), arbiters().create("random"), 0, path, cfg, fps=5, size=(96, 80)
    )
    assert res.metrics.time_s == 2.0 and not res.metrics.passes
    assert _frames(path) == (math.floor(2.0 * 5) + 1, (80, 96, 3))


def test_a_run_of_cycles_records_every_cycle_and_speed_skips_time(tmp_path) -> None:
    cfg = replace(KIN, time_limit=1.0, cycles=2)
    path = tmp_path / "run.mp4"
    record_video(scenarios().create("one-door-v0"), arbiters().create("random"), 3, path, cfg, fps=10, speed=2.0)
    assert _frames(path) == (2 * (math.floor(1.0 * 10 / 2) + 1), (480, 480, 3))


def test_the_frame_shows_the_robot_where_it_is_and_its_laser_fan() -> None:
    with Simulation(scenarios().create("one-door-v0"), 1, KIN) as sim:
        sim.reset(0)
        drawer = FrameDrawer(sim.arena, (300, 300))
        frame = drawer.draw(sim)
        x, y, yaw = sim.world.robots[0].pose
        back = 0.5 * sim.config.world.robot.radius  # behind the centre: off the white heading line
        px, py = drawer._view.px(x - back * math.cos(yaw), y - back * math.sin(yaw))
        assert tuple(frame[round(py), round(px)]) == ROBOT_COLOURS[0]  # the disc at the true pose
        no_laser = FrameDrawer(sim.arena, (300, 300), laser=False).draw(sim)
        # the fan: pixels ahead of the robot, between it and the wall the laser hits, differ with the fan drawn
        r = float(sim.observations[0].readings.laser[90]) * 0.6
        qx, qy = drawer._view.px(x + r * math.cos(yaw), y + r * math.sin(yaw))
        window = (slice(int(qy) - 2, int(qy) + 3), slice(int(qx) - 2, int(qx) + 3))
        assert (frame[window] != no_laser[window]).any()
        assert tuple(frame[5:20, 6:40].reshape(-1, 3).min(axis=0)) < (80, 80, 80)  # the time stamp's ink


def test_a_door_estimate_is_drawn_where_odometry_puts_it() -> None:
    door = TrackedDoor(cx=1.0, cy=0.0, nx=1.0, ny=0.0, width=0.2, last_seen=0.0)
    (ax, ay), (bx, by) = door_ends(door, np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 0.0]))
    assert (ax, ay, bx, by) == pytest.approx((1.0, 0.1, 1.0, -0.1))
    # odometry 0.5 m off and turned 90°: the estimate moves and turns with the robot's belief
    (ax, ay), (bx, by) = door_ends(door, np.array([0.0, 0.0, math.pi / 2]), np.array([0.5, 0.0, 0.0]))
    assert (ax, ay, bx, by) == pytest.approx((-0.1, 0.5, 0.1, 0.5))


def test_frames_of_the_pettingzoo_env_become_a_video(tmp_path) -> None:
    env = parallel_env(n_robots=2, render_mode="rgb_array", motion="kinematic", render_size=(64, 48))
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(5):
        env.step({a: 3 for a in env.agents})
        frames.append(env.render())
    schematic = draw_frame(env.sim, (128, 96))
    env.close()
    path = tmp_path / "env.mp4"
    assert write_video(frames, path, fps=env.metadata["render_fps"]) == 6
    assert _frames(path) == (6, (48, 64, 3))
    assert schematic.shape == (96, 128, 3)


def test_what_cannot_be_recorded_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(VideoError, match=r"\.gif or \.mp4"):
        VideoRecorder(tmp_path / "x.avi")
    with pytest.raises(VideoError, match="even"):
        VideoRecorder(tmp_path / "x.mp4", size=(101, 80))
    with pytest.raises(VideoError, match="fps"):
        VideoRecorder(tmp_path / "x.gif", fps=0)


def test_immunav_run_records(tmp_path, capsys) -> None:
    path = tmp_path / "sub" / "run.gif"
    argv = ["run", "--motion", "kinematic", "--time-limit", "1", "--record", str(path), "--fps", "5"]
    assert main([*argv, "--size", "96x64", "--no-laser"]) == 0
    assert _frames(path) == (6, (64, 96, 3))
    assert f"wrote {path}" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--fps", "5"], "--record, which was not given"),
        (["--record", "x.gif", "--size", "10x10"], "'10x10': must be"),
        (["--record", "x.gif", "--size", "64x99999"], "4096"),
        (["--record", "x.gif", "--size", "big"], "WIDTHxHEIGHT"),
        (["--record", "x.webm"], ".gif or .mp4"),
        (["--speed", "2"], "--gui or --record"),
    ],
)
def test_recording_options_are_checked(argv, message, capsys) -> None:
    try:
        code = main(["run", "--time-limit", "1", *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_the_recording_benchmark_reports_its_three_rows() -> None:
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "recording.py"
    spec = importlib.util.spec_from_file_location("bench_recording", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.run(repeats=1, seconds=1.0, size=(96, 96))
    assert [r["what"] for r in res["rows"]] == ["plain", "gif", "mp4"]
    assert [r["frames"] for r in res["rows"]] == [0, 11, 11] and all(r["wall_s"] > 0 for r in res["rows"])
    assert "recorded as MP4" in mod.format_result(res)


def test_a_video_path_that_cannot_be_written_fails_before_the_run(tmp_path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    assert main(["run", "--time-limit", "1", "--record", str(blocker / "x.mp4")]) == 2
    err = capsys.readouterr()
    assert err.err.strip() == (
        f"immunav run: error: cannot write --record file {str(blocker / 'x.mp4')!r}: {str(blocker)!r} is a file, "
        "not a folder"
    )
    assert err.out == ""
