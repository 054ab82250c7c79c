"""Stall-prone variants of the paper's room: where an arbiter's memory and choices should show.

From region B of ``one-door-v0`` the door lies within ~30° of the robot's way, so nearly any sensible arbiter
passes it the same way. These rooms make it harder, each in one way (``docs/idiotypic.md`` §8.2 has the figures):

| id | what changes | why it is hard |
|---|---|---|
| ``corner-door-v0`` | the door 0.05 m from the north-east corner (``door_offset`` 0.34 m) | the east wall and the door frame raise object antigens together; the door is seen at a slant from most of region B |
| ``deep-jambs-v0`` | two jambs 0.15 m deep stand into the room on both sides of the door (a 0.22 m wide passage) | an oblique approach meets a jamb's end; the robot must line up before it enters |
| ``dead-end-v0`` | a U-shaped alcove in region B (0.3 m wide inside, 0.25 m deep), closed towards the door, open to the south | a robot that starts inside cannot see the door and faces walls on three sides; heading for the door walks into the closed end |
| ``one-door-anywhere-v0`` | starts anywhere in the room, facing anywhere | the door may be behind, beside or right next to the robot |

Every other dimension is the paper's (``one-door-v0``); every option of ``one-door-v0`` applies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .one_door import OneDoor, OneDoorConfig

__all__ = ["CornerDoor", "DeepJambs", "DeadEnd", "OneDoorAnywhere"]


@dataclass(frozen=True)
class CornerDoorConfig(OneDoorConfig):
    door_offset: float = 0.34


@dataclass(frozen=True)
class DeepJambsConfig(OneDoorConfig):
    jamb_depth: float = 0.15


@dataclass(frozen=True)
class DeadEndConfig(OneDoorConfig):
    dead_end: bool = True


@dataclass(frozen=True)
class AnywhereConfig(OneDoorConfig):
    start_region: Literal["b", "anywhere"] = "anywhere"


class CornerDoor(OneDoor):
    """The paper's room with its door 0.05 m from a corner."""

    Config = CornerDoorConfig
    description = "The paper's room with the door 0.05 m from the north-east corner."


class DeepJambs(OneDoor):
    """The paper's room with 0.15 m jambs standing into the room either side of the door."""

    Config = DeepJambsConfig
    description = "The paper's room with 0.15 m deep door jambs standing into the room."


class DeadEnd(OneDoor):
    """The paper's room with a U-shaped dead end in region B."""

    Config = DeadEndConfig
    description = "The paper's room with a U-shaped alcove in region B, closed towards the door."


class OneDoorAnywhere(OneDoor):
    """The paper's room, starting anywhere in it, facing anywhere."""

    Config = AnywhereConfig
    description = "The paper's room, starting anywhere in it with any heading."
