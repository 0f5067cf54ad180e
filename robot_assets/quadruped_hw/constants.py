"""The physical Ant-like quadruped of the paper's S11: 160 mm torso disk, hips on a 90 mm radius,
80 mm upper and 160 mm lower links, eight Hiwonder HTD-45H bus servos (1000 counts over 240 degrees).

Joint names and order match `robot_assets.quadruped`, so a tape recorded there maps joint for joint.
Ranges are what the servo horn and the printed links allow, well inside the servo's +-120 degrees.
"""

from __future__ import annotations

import math
from pathlib import Path

NAME = "quadruped_hw"
XML_PATH = Path(__file__).with_name("quadruped_hw.xml")
LEGS = ("front_left", "front_right", "back_left", "back_right")
JOINT_NAMES = tuple(f"{leg}_hip" for leg in LEGS) + tuple(f"{leg}_ankle" for leg in LEGS)
ACTUATOR_NAMES = JOINT_NAMES
ROOT_JOINT = "root"
TORSO_BODY = "torso"
IMU_SITE = "imu"
FOOT_SITES = tuple(f"{leg}_foot" for leg in LEGS)
HOME_KEYFRAME = "home"
TORSO_RADIUS = 0.080
TORSO_THICKNESS = 0.030
HIP_RADIUS = 0.090
UPPER_LINK = 0.080
LOWER_LINK = 0.160
NOMINAL_TORSO_HEIGHT = 0.13
FALL_HEIGHT = 0.05
_deg = math.radians
JOINT_RANGES = {
    **{f"{leg}_hip": (_deg(-60), _deg(60)) for leg in LEGS},
    "front_left_ankle": (_deg(10), _deg(110)),
    "front_right_ankle": (_deg(-110), _deg(-10)),
    "back_left_ankle": (_deg(-110), _deg(-10)),
    "back_right_ankle": (_deg(10), _deg(110)),
}
# HTD-45H / LX-16A: 1000 counts over 240 degrees
SERVO_COUNTS_PER_RAD = 1000.0 / math.radians(240.0)
SERVO_MODEL = "Hiwonder HTD-45H"
# stall torque of the HTD-45H at 12 V is ~45 kg cm (4.4 N m); the model uses a conservative 3 N m
MAX_TORQUE = 3.0
