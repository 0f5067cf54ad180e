"""The batched body state and the observation vector, as torch functions of qpos/qvel (device-agnostic)."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from selfexp.robots import ANT_OBSERVATION

DOF_VEL_SCALE = 0.2  # IsaacLab Ant: joint velocities x 0.2 in the observation and the energy cost
ANGVEL_SCALE = 1.0
# a floating base's free joint: qpos starts with the torso position and (w, x, y, z) orientation, qvel with its
# world-frame linear and body-frame angular velocity
FREE_POS, FREE_QUAT = slice(0, 3), slice(3, 7)
FREE_LINVEL, FREE_ANGVEL = slice(0, 3), slice(3, 6)


@dataclass
class BodyState:
    """Everything rewards and observations read, for N worlds at once (all tensors lead with N)."""

    pos: torch.Tensor  # (N, 3) torso position, world frame
    quat: torch.Tensor  # (N, 4) torso orientation (w, x, y, z)
    rot: torch.Tensor  # (N, 3, 3) torso rotation matrix (body -> world)
    linvel_world: torch.Tensor  # (N, 3)
    linvel_body: torch.Tensor  # (N, 3)
    angvel_body: torch.Tensor  # (N, 3)
    joint_pos: torch.Tensor  # (N, J) radians
    joint_vel: torch.Tensor  # (N, J) rad/s
    joint_pos_scaled: torch.Tensor  # (N, J) in [-1, 1] over the joint range
    action: torch.Tensor  # (N, J) action applied this step
    prev_action: torch.Tensor  # (N, J) action of the previous step (0 after a reset)
    potential: torch.Tensor  # (N,) -distance to the walk target / physics dt
    prev_potential: torch.Tensor  # (N,)
    yaw_streak_s: torch.Tensor  # (N,) seconds of uninterrupted wiggle in the chosen direction
    up_proj: torch.Tensor  # (N,) z of the torso's up axis
    heading_proj: torch.Tensor  # (N,) torso forward axis projected on the direction to the target
    to_target: torch.Tensor  # (N, 2) target minus torso position in the ground plane
    fallen: torch.Tensor  # (N,) bool, torso below the fall height


def quat_to_rot(q: torch.Tensor) -> torch.Tensor:
    """Rotation matrices (N, 3, 3) of unit quaternions (N, 4) in MuJoCo's (w, x, y, z) order."""
    w, x, y, z = q.unbind(-1)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return torch.stack(
        (
            1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy),
            2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx),
            2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy),
        ),
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)  # fmt: skip


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Angles wrapped to (-pi, pi]."""
    return torch.atan2(torch.sin(a), torch.cos(a))


def potential(pos_xy: torch.Tensor, target_xy: torch.Tensor, physics_dt: float) -> torch.Tensor:
    """IsaacLab's locomotion potential: minus the ground distance to the target over the physics step."""
    return -torch.linalg.vector_norm(target_xy - pos_xy, dim=-1) / physics_dt


def body_state(
    qpos: torch.Tensor,
    qvel: torch.Tensor,
    *,
    joint_qpos_idx: torch.Tensor,
    joint_dof_idx: torch.Tensor,
    joint_lower: torch.Tensor,
    joint_upper: torch.Tensor,
    action: torch.Tensor,
    prev_action: torch.Tensor,
    prev_potential: torch.Tensor,
    yaw_streak_s: torch.Tensor,
    target_xy: torch.Tensor,
    physics_dt: float,
    fall_height: float,
) -> BodyState:
    """The BodyState of N floating-base robots from their qpos (N, nq) and qvel (N, nv)."""
    pos = qpos[:, FREE_POS]
    quat = qpos[:, FREE_QUAT]
    rot = quat_to_rot(quat)
    linvel_world = qvel[:, FREE_LINVEL]
    linvel_body = torch.einsum("nji,nj->ni", rot, linvel_world)  # R^T v
    angvel_body = qvel[:, FREE_ANGVEL]
    joint_pos = qpos[:, joint_qpos_idx]
    joint_vel = qvel[:, joint_dof_idx]
    joint_pos_scaled = (2 * joint_pos - joint_upper - joint_lower) / (joint_upper - joint_lower)
    to_target = target_xy - pos[:, 0:2]
    to_target_dir = to_target / torch.linalg.vector_norm(to_target, dim=-1, keepdim=True).clamp_min(1e-9)
    heading_proj = (rot[:, 0:2, 0] * to_target_dir).sum(-1)
    return BodyState(
        pos=pos,
        quat=quat,
        rot=rot,
        linvel_world=linvel_world,
        linvel_body=linvel_body,
        angvel_body=angvel_body,
        joint_pos=joint_pos,
        joint_vel=joint_vel,
        joint_pos_scaled=joint_pos_scaled,
        action=action,
        prev_action=prev_action,
        potential=potential(pos[:, 0:2], target_xy, physics_dt),
        prev_potential=prev_potential,
        yaw_streak_s=yaw_streak_s,
        up_proj=rot[:, 2, 2],
        heading_proj=heading_proj,
        to_target=to_target,
        fallen=pos[:, 2] < fall_height,
    )


def observation(s: BodyState) -> torch.Tensor:
    """The authors' Ant observation, its parts in selfexp.robots.ANT_OBSERVATION's order: 12 torso terms,
    normalised joint positions, scaled joint velocities, previous action (36 numbers for 8 joints, 66 for 18)."""
    w, x, y, z = s.quat.unbind(-1)
    roll = torch.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    yaw = torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    angle_to_target = wrap_angle(torch.atan2(s.to_target[:, 1], s.to_target[:, 0]) - yaw)
    parts = {
        "torso_z": s.pos[:, 2:3],
        "torso_linvel_body": s.linvel_body,
        "torso_angvel_body": s.angvel_body * ANGVEL_SCALE,
        "yaw": yaw[:, None],
        "roll": roll[:, None],
        "angle_to_target": angle_to_target[:, None],
        "up_proj": s.up_proj[:, None],
        "heading_proj": s.heading_proj[:, None],
        "joint_pos_normalised": s.joint_pos_scaled,
        "joint_vel_scaled": s.joint_vel * DOF_VEL_SCALE,
        "previous_action": s.action,  # the action just applied: the "previous action" of the next decision
    }
    return torch.cat([parts[name] for name, _ in ANT_OBSERVATION], dim=-1)
