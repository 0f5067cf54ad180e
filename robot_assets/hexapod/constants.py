"""Hexapod: six 3-joint legs (coxa yaw, femur pitch, tibia pitch), 18 actuated joints, written for selfexp.

Action order: the six coxae, then the six femurs, then the six tibiae, legs in LEGS order.
"""

from __future__ import annotations

import math
from pathlib import Path

NAME = "hexapod"
XML_PATH = Path(__file__).with_name("hexapod.xml")
# legs counter-clockwise from the front right; their mounting angle on the torso (degrees, 0 = +x forward)
LEGS = ("front_right", "front_left", "middle_left", "back_left", "back_right", "middle_right")
LEG_ANGLES_DEG = {
    "front_right": -45.0,
    "front_left": 45.0,
    "middle_left": 90.0,
    "back_left": 135.0,
    "back_right": -135.0,
    "middle_right": -90.0,
}
SEGMENTS = ("coxa", "femur", "tibia")
JOINT_NAMES = tuple(f"{leg}_{seg}" for seg in SEGMENTS for leg in LEGS)
ACTUATOR_NAMES = JOINT_NAMES
ROOT_JOINT = "root"
TORSO_BODY = "torso"
IMU_SITE = "imu"
FOOT_SITES = tuple(f"{leg}_foot" for leg in LEGS)
HOME_KEYFRAME = "home"
TORSO_RADIUS = 0.20
TORSO_HALF_HEIGHT = 0.04
COXA_LENGTH = 0.08
FEMUR_LENGTH = 0.20
TIBIA_LENGTH = 0.30
# home pose: femur raised, tibia pointing down
HOME_FEMUR = 0.35
HOME_TIBIA = 1.55
NOMINAL_TORSO_HEIGHT = 0.24
FALL_HEIGHT = 0.10
_deg = math.radians
JOINT_RANGES = {
    **{f"{leg}_coxa": (_deg(-40), _deg(40)) for leg in LEGS},
    **{f"{leg}_femur": (_deg(-60), _deg(80)) for leg in LEGS},
    **{f"{leg}_tibia": (_deg(20), _deg(120)) for leg in LEGS},
}
MAX_TORQUE = 7.5
