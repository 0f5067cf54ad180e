"""Builds quadruped_hw.xml with dm_control's mjcf: `python -m robot_assets.quadruped_hw.build`."""

from __future__ import annotations

import math

from dm_control import mjcf

from robot_assets._mjcf import new_model
from robot_assets.quadruped_hw import constants as C

# leg direction (unit vector in the torso plane) and the sign of the knee axis, per leg
_LEGS = {
    "front_left": ((1, 1), (-1, 1)),
    "front_right": ((-1, 1), (1, 1)),
    "back_left": ((-1, -1), (-1, 1)),
    "back_right": ((1, -1), (1, 1)),
}


def build() -> mjcf.RootElement:
    root = new_model(C.NAME, armature=0.005, damping=0.05, density=1240.0, max_torque=C.MAX_TORQUE)  # PLA
    torso = root.worldbody.add("body", name=C.TORSO_BODY, pos=(0, 0, C.NOMINAL_TORSO_HEIGHT))
    torso.add("freejoint", name=C.ROOT_JOINT)
    torso.add(
        "geom",
        name="torso_geom",
        type="cylinder",
        size=(C.TORSO_RADIUS, C.TORSO_THICKNESS / 2),
        density=600.0,
    )
    torso.add("site", name=C.IMU_SITE, pos=(0, 0, 0), size=(0.01,))
    for leg, ((dx, dy), (ax, ay)) in _LEGS.items():
        n = math.hypot(dx, dy)
        ux, uy = dx / n, dy / n
        hip = torso.add("body", name=f"{leg}_thigh", pos=(C.HIP_RADIUS * ux, C.HIP_RADIUS * uy, 0))
        lo, hi = C.JOINT_RANGES[f"{leg}_hip"]
        hip.add("joint", name=f"{leg}_hip", type="hinge", axis=(0, 0, 1), range=(lo, hi))
        hip.add(
            "geom",
            name=f"{leg}_thigh_geom",
            type="capsule",
            fromto=(0, 0, 0, C.UPPER_LINK * ux, C.UPPER_LINK * uy, 0),
            size=(0.012,),
        )
        shin = hip.add("body", name=f"{leg}_shin", pos=(C.UPPER_LINK * ux, C.UPPER_LINK * uy, 0))
        lo, hi = C.JOINT_RANGES[f"{leg}_ankle"]
        shin.add("joint", name=f"{leg}_ankle", type="hinge", axis=(ax, ay, 0), range=(lo, hi))
        shin.add(
            "geom",
            name=f"{leg}_shin_geom",
            type="capsule",
            fromto=(0, 0, 0, C.LOWER_LINK * ux, C.LOWER_LINK * uy, 0),
            size=(0.010,),
        )
        shin.add("site", name=f"{leg}_foot", pos=(C.LOWER_LINK * ux, C.LOWER_LINK * uy, 0), size=(0.01,))
    for name in C.JOINT_NAMES:
        root.actuator.add("motor", name=name, joint=name)
    # standing pose; qpos order is per leg (hip, ankle) in body order
    home = [0.0, 0.0, C.NOMINAL_TORSO_HEIGHT, 1.0, 0.0, 0.0, 0.0]
    for leg in _LEGS:
        lo, hi = C.JOINT_RANGES[f"{leg}_ankle"]
        home += [0.0, 0.9 if hi > 0 else -0.9]
    root.keyframe.add("key", name=C.HOME_KEYFRAME, qpos=home)
    return root


def to_xml() -> str:
    return build().to_xml_string(precision=8)


if __name__ == "__main__":
    C.XML_PATH.write_text(to_xml())
    print(f"wrote {C.XML_PATH}")
