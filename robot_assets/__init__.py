"""MJCF models and constants modules of the robots (`quadruped`, `hexapod`, `quadruped_hw`)."""

from __future__ import annotations

import importlib
from types import ModuleType

ROBOTS = ("quadruped", "hexapod", "quadruped_hw")


def constants(robot: str) -> ModuleType:
    """The constants module of a robot, e.g. `constants("hexapod").JOINT_NAMES`."""
    if robot not in ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; choose one of {', '.join(ROBOTS)}")
    return importlib.import_module(f"robot_assets.{robot}.constants")
