"""Every robot compiles, with the expected actuators in the constants' order."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import robot_assets
from selfexp.robots import RobotModelError, compile_model

EXPECTED_ACTUATORS = {"quadruped": 8, "hexapod": 18, "quadruped_hw": 8}


@pytest.mark.parametrize("robot", robot_assets.ROBOTS)
def test_robot_compiles_with_actuators_in_constants_order(robot):
    r = compile_model(robot)
    C = robot_assets.constants(robot)
    assert r.model.nu == EXPECTED_ACTUATORS[robot]
    assert tuple(r.model.actuator(i).name for i in range(r.model.nu)) == tuple(C.ACTUATOR_NAMES)
    # each actuator drives the joint of the same name
    for i, name in enumerate(C.JOINT_NAMES):
        assert r.model.joint(r.model.actuator_trnid[i, 0]).name == name
    # the constants' ranges are the model's ranges
    for name, (lo, hi) in C.JOINT_RANGES.items():
        jr = r.model.joint(name).range
        assert jr[0] == pytest.approx(lo) and jr[1] == pytest.approx(hi)
    for site in (C.IMU_SITE, *C.FOOT_SITES):
        assert r.model.site(site).id >= 0
    assert r.model.body(C.TORSO_BODY).id == 1
    assert r.model.opt.timestep == pytest.approx(1 / 120)
    # the home pose keeps every joint inside its range
    q = r.home_qpos[r.qpos_adr]
    assert np.all(q >= r.joint_lower - 1e-9) and np.all(q <= r.joint_upper + 1e-9)


def test_quadruped_has_canonical_ant_proportions():
    m = compile_model("quadruped").model
    assert m.geom("torso_geom").size[0] == pytest.approx(0.25)
    hip = m.body("front_left_thigh").pos
    assert math.hypot(hip[0], hip[1]) == pytest.approx(0.283, abs=1e-3)
    shin_len = 2 * m.geom("front_left_shin_geom").size[1]
    thigh_len = 2 * m.geom("front_left_thigh_geom").size[1]
    assert thigh_len == pytest.approx(0.283, abs=1e-3)
    assert shin_len == pytest.approx(0.566, abs=1e-3)


def test_quadruped_hw_matches_the_paper_geometry():
    C = robot_assets.constants("quadruped_hw")
    m = compile_model("quadruped_hw").model
    assert 2 * m.geom("torso_geom").size[0] == pytest.approx(0.160)
    hip = m.body("front_left_thigh").pos
    assert math.hypot(hip[0], hip[1]) == pytest.approx(0.090)
    assert 2 * m.geom("front_left_thigh_geom").size[1] == pytest.approx(0.080)
    assert 2 * m.geom("front_left_shin_geom").size[1] == pytest.approx(0.160)
    # same joints, same order as the simulated quadruped, so tapes map joint for joint
    assert C.JOINT_NAMES == robot_assets.constants("quadruped").JOINT_NAMES
    # every range is one a 240-degree bus servo can reach around its neutral
    for lo, hi in C.JOINT_RANGES.values():
        assert -math.radians(120) <= lo < hi <= math.radians(120)


@pytest.mark.parametrize("robot", ["hexapod", "quadruped_hw"])
def test_committed_xml_matches_its_builder(robot):
    import importlib

    build = importlib.import_module(f"robot_assets.{robot}.build")
    assert robot_assets.constants(robot).XML_PATH.read_text() == build.to_xml()


def test_unknown_robot_and_broken_model_give_one_line_errors(tmp_path):
    with pytest.raises(RobotModelError, match="unknown robot 'hexapd'; choose one of quadruped, hexapod"):
        compile_model("hexapd")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body><geom type='sphere'/></body></worldbody>")
    with pytest.raises(RobotModelError, match=r"failed to compile") as exc:
        compile_model("quadruped", bad)
    assert "\n" not in str(exc.value)
    wrong = tmp_path / "wrong.xml"
    wrong.write_text(
        "<mujoco><worldbody><body><freejoint/><geom size='.1'/><body><joint name='j'/><geom size='.1'/>"
        "</body></body></worldbody><actuator><motor joint='j' name='j'/></actuator></mujoco>"
    )
    with pytest.raises(RobotModelError, match="do not match the constants' order"):
        compile_model("quadruped", wrong)


def test_mujoco_version_is_the_pinned_one():
    assert mujoco.__version__ == "3.3.0"
