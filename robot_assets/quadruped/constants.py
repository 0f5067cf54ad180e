"""Ant-like quadruped: names, ranges and nominal values (action order = IsaacLab's Ant: hips, then ankles)."""

from __future__ import annotations

import math
from pathlib import Path

NAME = "quadruped"
XML_PATH = Path(__file__).with_name("quadruped.xml")
LEGS = ("front_left", "front_right", "back_left", "back_right")
# actuated joints in action order; actuators carry the same names
JOINT_NAMES = tuple(f"{leg}_hip" for leg in LEGS) + tuple(f"{leg}_ankle" for leg in LEGS)
ACTUATOR_NAMES = JOINT_NAMES
ROOT_JOINT = "root"
TORSO_BODY = "torso"
IMU_SITE = "imu"
FOOT_SITES = tuple(f"{leg}_foot" for leg in LEGS)
HOME_KEYFRAME = "home"
# torso height standing on the home pose after settling (m)
NOMINAL_TORSO_HEIGHT = 0.54
# torso height below which the robot counts as fallen (IsaacLab Ant's termination height)
FALL_HEIGHT = 0.31
_deg = math.radians
JOINT_RANGES = {
    **{f"{leg}_hip": (_deg(-40), _deg(40)) for leg in LEGS},
    "front_left_ankle": (_deg(30), _deg(100)),
    "front_right_ankle": (_deg(-100), _deg(-30)),
    "back_left_ankle": (_deg(-100), _deg(-30)),
    "back_right_ankle": (_deg(30), _deg(100)),
}
# actuator torque at |action| = 1 (N m): IsaacLab's action_scale 0.5 x joint gear 15
MAX_TORQUE = 7.5
