"""Observations of a robot pinned in place (its odometry never moves): for the stall tests."""

from __future__ import annotations

import numpy as np

from immunav.framework import Behaviour, Observation, Readings

ANGLES = np.linspace(-np.pi / 2, np.pi / 2, 181)


def observation(
    laser: np.ndarray, antigens: np.ndarray, t: float, running: Behaviour | None, since: float, collisions: int = 0
) -> Observation:
    """A hand-made observation: ``laser`` ranges, sonar 1 m, no door seen, odometry at the origin."""
    return Observation(
        readings=Readings(laser, np.full(8, 1.0), ANGLES, 0.4),
        antigens=np.asarray(antigens, dtype=bool),
        door=None,
        sighting=None,
        odom=np.zeros(3),
        time=t,
        running=running,
        running_since=since,
        running_done=False,
        preemptible=True,
        in_contact=False,
        new_collision=False,
        collisions=collisions,
        stuck=False,
        door_width=0.22,
    )


def pinned_obs(t: float, antigens: np.ndarray, running: Behaviour | None, since: float = 0.0) -> Observation:
    """The robot at the origin facing a wall 0.2 m ahead, at time ``t``, ``running`` since ``since``."""
    return observation(np.full(181, 0.2), antigens, t, running, since)
