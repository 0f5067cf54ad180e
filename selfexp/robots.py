"""Robot models: a robot's compiled MJCF plus the index maps the batched environment needs."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache, cached_property
from pathlib import Path
from types import ModuleType
from typing import Protocol

import mujoco
import numpy as np

import robot_assets


class Robot(Protocol):
    """A trained robot as the runner, the manifest and the tapes read it (RobotModel, SawyerArm)."""

    name: str
    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray
    joint_lower: np.ndarray
    joint_upper: np.ndarray

    @property
    def num_joints(self) -> int: ...

    @property
    def obs_layout(self) -> ObsLayout: ...

    @property
    def obs_dim(self) -> int: ...

    @property
    def action_dim(self) -> int: ...


class RobotModelError(ValueError):
    """A robot model that does not compile or does not match its constants module."""


@dataclass(frozen=True)
class ObsLayout:
    """An observation vector's parts, in order: each part's name and size, and the slice it takes."""

    parts: tuple[tuple[str, int], ...]

    @property
    def dim(self) -> int:
        return sum(size for _, size in self.parts)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.parts)

    @cached_property
    def slices(self) -> dict[str, slice]:
        out, start = {}, 0
        for name, size in self.parts:
            out[name] = slice(start, start + size)
            start += size
        return out

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def records(self) -> list[dict]:
        """The manifest's `observation_layout`: name, start and stop of each part."""
        return [{"name": name, "start": s.start, "stop": s.stop} for name, s in self.slices.items()]


# the authors' IsaacLab Ant observation (selfexp.envs.state.observation builds it in this order): each part's name
# and size, None for one number per actuated joint
ANT_OBSERVATION: tuple[tuple[str, int | None], ...] = (
    ("torso_z", 1),
    ("torso_linvel_body", 3),
    ("torso_angvel_body", 3),
    ("yaw", 1),
    ("roll", 1),
    ("angle_to_target", 1),
    ("up_proj", 1),
    ("heading_proj", 1),
    ("joint_pos_normalised", None),
    ("joint_vel_scaled", None),
    ("previous_action", None),
)


def ant_layout(num_joints: int) -> ObsLayout:
    """The Ant observation's layout for a robot with `num_joints` actuated joints."""
    return ObsLayout(tuple((name, num_joints if size is None else size) for name, size in ANT_OBSERVATION))


@dataclass(frozen=True)
class RobotModel:
    """A compiled robot with the addresses the batched environment needs."""

    name: str
    constants: ModuleType
    model: mujoco.MjModel
    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray  # actuated joints' qpos addresses, action order
    dof_adr: np.ndarray  # actuated joints' dof addresses, action order
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    home_qpos: np.ndarray
    nstate: int
    obs_layout: ObsLayout

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def obs_dim(self) -> int:
        return self.obs_layout.dim

    @property
    def action_dim(self) -> int:
        return self.num_joints  # one position target per actuated joint


# robot.cone: the friction cone of the model file (null), or one set at load. GPU engines pick another tangent frame
# for capsule-plane contacts than MuJoCo C, so with pyramidal cones they drift apart; elliptic ones agree
CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


def compile_model(robot: str, xml_path: str | Path | None = None, cone: str | None = None) -> RobotModel:
    """Compile a robot's MJCF (or `xml_path`), set its friction cone when given, and check its actuators against
    the constants module."""
    if robot not in robot_assets.ROBOTS:
        raise RobotModelError(f"unknown robot {robot!r}; choose one of {', '.join(robot_assets.ROBOTS)}")
    C = robot_assets.constants(robot)
    path = Path(xml_path) if xml_path is not None else C.XML_PATH
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise RobotModelError(f"robot {robot!r}: model file {path} failed to compile: {msg}") from None
    if cone is not None:
        model.opt.cone = CONES[cone]
    actuators = tuple(model.actuator(i).name for i in range(model.nu))
    if actuators != tuple(C.ACTUATOR_NAMES):
        raise RobotModelError(
            f"robot {robot!r}: actuators {actuators} do not match the constants' order {tuple(C.ACTUATOR_NAMES)}"
        )
    qpos_adr, dof_adr = [], []
    for i in range(model.nu):
        jid = model.actuator_trnid[i, 0]
        if model.joint(jid).name != C.JOINT_NAMES[i]:
            raise RobotModelError(
                f"robot {robot!r}: actuator {actuators[i]} drives joint {model.joint(jid).name}"
            )
        qpos_adr.append(model.jnt_qposadr[jid])
        dof_adr.append(model.jnt_dofadr[jid])
    jids = [model.joint(n).id for n in C.JOINT_NAMES]
    lower = model.jnt_range[jids, 0].copy()
    upper = model.jnt_range[jids, 1].copy()
    key = model.key(C.HOME_KEYFRAME).id
    return RobotModel(
        name=robot,
        constants=C,
        model=model,
        joint_names=tuple(C.JOINT_NAMES),
        qpos_adr=np.asarray(qpos_adr),
        dof_adr=np.asarray(dof_adr),
        joint_lower=lower,
        joint_upper=upper,
        home_qpos=model.key_qpos[key].copy(),
        nstate=mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS),
        obs_layout=ant_layout(len(C.JOINT_NAMES)),
    )


@cache
def robot_model(robot: str, cone: str | None = None) -> RobotModel:
    """Cached `compile_model` for the bundled model files."""
    return compile_model(robot, cone=cone)


# Meta-World v3's Sawyer: the seven arm joints (what reference episodes record as joint angles); the gripper
# fingers r_close/l_close are driven by the 4th action, the hand by a mocap body (3 actions)
SAWYER_ARM_JOINTS = tuple(f"right_j{i}" for i in range(7))
# v3's 39-dim observation (the authors ran v1, whose observation had 12 dims: hand, gripper, object, goal)
SAWYER_OBSERVATION = ObsLayout(
    (
        ("hand_pos", 3),
        ("gripper_distance", 1),
        ("object_0_pos", 3),
        ("object_0_quat", 4),
        ("object_1_pos", 3),
        ("object_1_quat", 4),
        ("previous_hand_pos", 3),
        ("previous_gripper_distance", 1),
        ("previous_object_0_pos", 3),
        ("previous_object_0_quat", 4),
        ("previous_object_1_pos", 3),
        ("previous_object_1_quat", 4),
        ("goal_pos", 3),
    )
)


@dataclass(frozen=True)
class SawyerArm:
    """Meta-World's Sawyer as the training runner sees a robot (one task's model: the arm is the same in all)."""

    model: mujoco.MjModel
    joint_names: tuple[str, ...]
    qpos_adr: np.ndarray  # the arm joints' qpos addresses
    joint_lower: np.ndarray
    joint_upper: np.ndarray
    name: str = "sawyer"
    action_dim: int = 4  # hand x, y, z displacement and gripper effort

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> SawyerArm:
        jids = [model.joint(n).id for n in SAWYER_ARM_JOINTS]
        return cls(
            model=model,
            joint_names=SAWYER_ARM_JOINTS,
            qpos_adr=model.jnt_qposadr[jids].copy(),
            joint_lower=model.jnt_range[jids, 0].copy(),
            joint_upper=model.jnt_range[jids, 1].copy(),
        )

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def obs_layout(self) -> ObsLayout:
        return SAWYER_OBSERVATION

    @property
    def obs_dim(self) -> int:
        return SAWYER_OBSERVATION.dim
