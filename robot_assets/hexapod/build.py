"""Builds hexapod.xml with dm_control's mjcf: `python -m robot_assets.hexapod.build`."""

from __future__ import annotations

import math

from dm_control import mjcf

from robot_assets._mjcf import new_model
from robot_assets.hexapod import constants as C


def build() -> mjcf.RootElement:
    root = new_model(C.NAME, armature=0.1, damping=0.5, density=5.0, max_torque=C.MAX_TORQUE)
    # written out so every engine reads the same contacts: MuJoCo >= 3.5 sums the two geoms' margins where 3.3 took
    # the larger, and pyramidal (MuJoCo's default) is the cone the CPU physics has always used; GPU engines pick
    # another tangent frame for capsule-plane contacts, so only robot.cone=elliptic agrees across engines
    root.option.cone = "pyramidal"
    root.find("geom", "floor").margin = 0.0
    root.default.geom.rgba = (0.2, 0.5, 0.8, 1.0)
    torso = root.worldbody.add("body", name=C.TORSO_BODY, pos=(0, 0, C.NOMINAL_TORSO_HEIGHT + 0.02))
    torso.add("freejoint", name=C.ROOT_JOINT)
    torso.add("camera", name="track", mode="trackcom", pos=(0, -2.5, 1.0), xyaxes=(1, 0, 0, 0, 0.3, 1))
    torso.add(
        "geom",
        name="torso_geom",
        type="ellipsoid",
        size=(C.TORSO_RADIUS, C.TORSO_RADIUS * 0.75, C.TORSO_HALF_HEIGHT),
        density=200.0,
    )
    torso.add("site", name=C.IMU_SITE, pos=(0, 0, 0), size=(0.02,))
    for leg in C.LEGS:
        a = math.radians(C.LEG_ANGLES_DEG[leg])
        ux, uy = math.cos(a), math.sin(a)
        # femur and tibia pitch about the horizontal axis perpendicular to the leg
        px, py = -uy, ux
        mount = (C.TORSO_RADIUS * ux, C.TORSO_RADIUS * 0.75 * uy, 0.0)
        coxa = torso.add("body", name=f"{leg}_coxa_link", pos=mount)
        coxa.add(
            "joint", name=f"{leg}_coxa", type="hinge", axis=(0, 0, 1), range=C.JOINT_RANGES[f"{leg}_coxa"]
        )
        coxa.add(
            "geom",
            name=f"{leg}_coxa_geom",
            type="capsule",
            size=(0.04,),
            fromto=(0, 0, 0, C.COXA_LENGTH * ux, C.COXA_LENGTH * uy, 0),
        )
        femur = coxa.add("body", name=f"{leg}_femur_link", pos=(C.COXA_LENGTH * ux, C.COXA_LENGTH * uy, 0))
        # positive femur angle lifts the knee: rotation about -p raises the +u direction
        femur.add(
            "joint",
            name=f"{leg}_femur",
            type="hinge",
            axis=(-px, -py, 0),
            range=C.JOINT_RANGES[f"{leg}_femur"],
        )
        femur.add(
            "geom",
            name=f"{leg}_femur_geom",
            type="capsule",
            size=(0.035,),
            fromto=(0, 0, 0, C.FEMUR_LENGTH * ux, C.FEMUR_LENGTH * uy, 0),
        )
        tibia = femur.add("body", name=f"{leg}_tibia_link", pos=(C.FEMUR_LENGTH * ux, C.FEMUR_LENGTH * uy, 0))
        # positive tibia angle folds the shin down
        tibia.add(
            "joint", name=f"{leg}_tibia", type="hinge", axis=(px, py, 0), range=C.JOINT_RANGES[f"{leg}_tibia"]
        )
        tibia.add(
            "geom",
            name=f"{leg}_tibia_geom",
            type="capsule",
            size=(0.03,),
            fromto=(0, 0, 0, C.TIBIA_LENGTH * ux, C.TIBIA_LENGTH * uy, 0),
        )
        tibia.add("site", name=f"{leg}_foot", pos=(C.TIBIA_LENGTH * ux, C.TIBIA_LENGTH * uy, 0), size=(0.02,))
    for name in C.JOINT_NAMES:
        root.actuator.add("motor", name=name, joint=name)
    home = [0.0, 0.0, C.NOMINAL_TORSO_HEIGHT + 0.02, 1.0, 0.0, 0.0, 0.0]
    for _leg in C.LEGS:
        home += [0.0, C.HOME_FEMUR, C.HOME_TIBIA]
    root.keyframe.add("key", name=C.HOME_KEYFRAME, qpos=home)
    return root


def to_xml() -> str:
    return build().to_xml_string(precision=8)


if __name__ == "__main__":
    C.XML_PATH.write_text(to_xml())
    print(f"wrote {C.XML_PATH}")
