"""The robots' contact margins and friction cone are written out so they mean the same on every engine, and writing
them out left MuJoCo C's physics exactly as it was."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import robot_assets

LEGGED = ("quadruped", "hexapod")
STEPS = 200


def _xml(robot: str) -> str:
    return robot_assets.constants(robot).XML_PATH.read_text()


def _as_before(xml: str) -> str:
    """The model as it was before: the floor inherits the default margin, the cone is MuJoCo's default."""
    assert xml.count(' cone="pyramidal"') == 1 and xml.count(' margin="0"/>') == 1
    return xml.replace(' cone="pyramidal"', "").replace(' margin="0"/>', "/>")


def _trajectory(model: mujoco.MjModel, seed: int) -> tuple[np.ndarray, int]:
    """qpos after every step from the home pose with random joint offsets and controls; and the most contacts seen."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[7:] += rng.uniform(-0.1, 0.1, model.nq - 7)
    data.qvel[:] = rng.normal(0.0, 0.1, model.nv)
    out, most = np.empty((STEPS, model.nq)), 0
    for t in range(STEPS):
        if t % 2 == 0:  # a control held for the env's 2 physics steps
            data.ctrl[:] = rng.uniform(-1.0, 1.0, model.nu)
        mujoco.mj_step(model, data)
        out[t] = data.qpos
        most = max(most, data.ncon)
    return out, most


@pytest.mark.parametrize("robot", LEGGED)
def test_explicit_floor_margin_and_cone_leave_the_cpu_physics_bit_identical(robot):
    now = mujoco.MjModel.from_xml_string(_xml(robot))
    before = mujoco.MjModel.from_xml_string(_as_before(_xml(robot)))
    floor = now.geom("floor").id
    assert now.opt.cone == before.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
    assert now.geom_margin[floor] == 0.0
    for seed in range(3):
        a, contacts = _trajectory(now, seed)
        b, _ = _trajectory(before, seed)
        assert contacts > 0  # the feet touched the floor, so the margin took part
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("robot", LEGGED)
def test_every_floor_contact_margin_is_the_same_under_max_and_sum(robot):
    """MuJoCo 3.3 takes the larger of two geoms' margins, >= 3.5 their sum: with the floor at 0 both agree."""
    model = mujoco.MjModel.from_xml_string(_xml(robot))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[2] -= 0.05  # pressed into the floor, so every foot is in contact
    mujoco.mj_forward(model, data)
    floor = model.geom("floor").id
    on_floor = [c for c in data.contact[: data.ncon] if floor in (c.geom1, c.geom2)]
    assert on_floor
    for c in on_floor:
        m1, m2 = model.geom_margin[c.geom1], model.geom_margin[c.geom2]
        assert c.includemargin == max(m1, m2) == m1 + m2


@pytest.mark.parametrize("robot", LEGGED)
def test_robot_cone_elliptic_is_the_model_file_with_an_elliptic_cone(robot):
    from selfexp.robots import compile_model, robot_model

    patched = compile_model(robot, cone="elliptic").model
    from_file = mujoco.MjModel.from_xml_string(_xml(robot).replace('cone="pyramidal"', 'cone="elliptic"'))
    assert patched.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    np.testing.assert_array_equal(_trajectory(patched, 0)[0], _trajectory(from_file, 0)[0])
    # the default stays the file's pyramidal cone, and the cached default model is not the patched one
    assert robot_model(robot).model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL


def test_robot_cone_reaches_the_training_env_and_bad_values_are_one_line():
    from conftest import ROOT
    from hydra import compose, initialize_config_dir

    from selfexp.config import register_configs
    from selfexp.training.app import to_train_config
    from selfexp.training.env import make_train_env

    register_configs()
    with initialize_config_dir(str(ROOT / "conf"), version_base="1.3"):
        tc = to_train_config(
            compose("train", overrides=["profile=smoke", "logger=none", "robot.cone=elliptic"])
        )
        with pytest.raises(SystemExit, match=r"^selfexp: invalid config: robot.cone='square': choose one of"):
            to_train_config(compose("train", overrides=["robot.cone=square"]))
    env = make_train_env(tc, "walk", num_envs=2, seed=0)
    try:
        assert env.robot.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    finally:
        env.close()
