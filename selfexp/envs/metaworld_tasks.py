"""The seven Meta-World v3 tasks' code batched in torch: each task's v2 reward, success flag and info terms as a
function of one step's `Frame` of every world, in float64 as Meta-World computes them, and what each task reads of
the physics (selfexp.envs.metaworld_batched steps the worlds, selfexp.envs.worker_pool collects the poses).

`tests/test_metaworld_batched.py` requires these to equal Meta-World's own within 1e-6 at every step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

F64 = torch.float64


# ------------------------------------------------------------------ Meta-World's reward utilities, batched
def tolerance(x: torch.Tensor, lower: float, upper: float, margin, sigmoid: str) -> torch.Tensor:
    """`metaworld.utils.reward_utils.tolerance` for a batch (value_at_margin 0.1); `margin` a float or a tensor
    of one margin per world, each 0 (the hard in/out case) or positive."""
    margin = torch.as_tensor(margin, dtype=F64)
    in_bounds = (lower <= x) & (x <= upper)
    safe = torch.where(margin > 0, margin, torch.ones_like(margin))
    d = torch.where(x < lower, lower - x, x - upper) / safe
    if sigmoid == "long_tail":
        scale = math.sqrt(1 / 0.1 - 1)
        soft = 1 / ((d * scale) ** 2 + 1)
    elif sigmoid == "gaussian":
        scale = math.sqrt(-2 * math.log(0.1))
        soft = torch.exp(-0.5 * (d * scale) ** 2)
    else:  # the seven tasks use these two
        raise ValueError(f"sigmoid {sigmoid!r}: the batched tasks use long_tail or gaussian")
    one = torch.ones_like(x)
    return torch.where(in_bounds, one, torch.where(margin > 0, soft, torch.zeros_like(x)))


def hamacher(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """`reward_utils.hamacher_product`: a·b / (a + b − a·b), 0 where the denominator is 0."""
    den = a + b - a * b
    return torch.where(
        den > 0, a * b / torch.where(den > 0, den, torch.ones_like(den)), torch.zeros_like(den)
    )


def norm(v: torch.Tensor) -> torch.Tensor:
    return torch.linalg.vector_norm(v, dim=-1)


@dataclass
class Frame:
    """What the task code reads of one step, every tensor (N, ...) float64: Meta-World's positions after the step,
    the clipped observation it hands to `evaluate_state`, the action, and each world's constants of the episode."""

    obs: torch.Tensor
    action: torch.Tensor  # float32, as Meta-World receives it
    tcp: torch.Tensor
    left_pad: torch.Tensor
    right_pad: torch.Tensor
    sites: dict[str, torch.Tensor]
    qpos: torch.Tensor
    touching: torch.Tensor | None  # the pads both press the main object (tasks with `needs_contacts`)
    c: dict[str, torch.Tensor]  # the episode's constants, by Meta-World's attribute names


def caging(
    f: Frame,
    obj: torch.Tensor,
    obj_radius: float,
    pad_success_thresh: float,
    xz_thresh: float,
    desired_gripper_effort: float = 1.0,
) -> torch.Tensor:
    """`SawyerXYZEnv._gripper_caging_reward` with high_density=True (what the seven tasks use)."""
    obj_init, init_tcp = f.c["obj_init_pos"], f.c["init_tcp"]
    pad_y = torch.stack([f.left_pad[:, 1], f.right_pad[:, 1]], dim=1)
    pad_to_obj = (pad_y - obj[:, 1:2]).abs()
    pad_to_objinit = (pad_y - obj_init[:, 1:2]).abs()
    lr_margin = (pad_to_objinit - pad_success_thresh).abs()
    lr = [
        tolerance(pad_to_obj[:, i], obj_radius, pad_success_thresh, lr_margin[:, i], "long_tail")
        for i in (0, 1)
    ]
    caging_y = hamacher(lr[0], lr[1])
    xz = [0, 2]
    xz_margin = norm(obj_init[:, xz] - init_tcp[:, xz]) - xz_thresh
    caging_xz = tolerance(norm(f.tcp[:, xz] - obj[:, xz]), 0.0, xz_thresh, xz_margin, "long_tail")
    # float32 maths, as Meta-World's min(max(0, action[-1]), effort) / effort on a float32 action
    effort = torch.tensor(desired_gripper_effort, dtype=torch.float32)
    closed = (torch.minimum(f.action[:, -1].clamp(min=0), effort) / effort).to(F64)
    cage = hamacher(caging_y, caging_xz)
    gripping = torch.where(cage > 0.97, closed, torch.zeros_like(closed))
    return (hamacher(cage, gripping) + cage) / 2


def terms(reward, success, near, grasp_success, grasp, in_place, obj_to_target) -> dict[str, torch.Tensor]:
    """A task's step in Meta-World's `info` keys (success and the parts of INFO_TERMS)."""
    out = dict(
        reward=reward,
        success=success,
        near_object=near,
        grasp_success=grasp_success,
        grasp_reward=grasp,
        in_place_reward=in_place,
        obj_to_target=obj_to_target,
    )
    return {
        k: torch.as_tensor(v, dtype=F64).expand_as(reward) if k != "reward" else v for k, v in out.items()
    }


# ------------------------------------------------------------------ the seven tasks (reward_function_version v2)
def hammer(f: Frame) -> dict:
    hand, hammer_pos = f.obs[:, :3], f.obs[:, 4:7]
    head = hammer_pos + hammer_pos.new_tensor([0.16, 0.06, 0.0])
    threshed = hammer_pos.clone()
    close = (hammer_pos[:, 0] - hand[:, 0]).abs() < 0.14 / 2.0  # HAMMER_HANDLE_LENGTH / 2
    threshed[:, 0] = torch.where(close, hand[:, 0], hammer_pos[:, 0])
    ideal = hammer_pos.new_tensor([1.0, 0.0, 0.0, 0.0])
    quat = (1.0 - norm(f.obs[:, 7:11] - ideal) / 0.4).clamp(min=0.0)
    grab = caging(f, threshed, obj_radius=0.015, pad_success_thresh=0.02, xz_thresh=0.01)
    lifted = (head[:, 2] > 0.02).to(F64)
    in_place = 0.1 * lifted + 0.9 * tolerance(norm(f.c["_target_pos"] - head), 0.0, 0.02, 0.2, "long_tail")
    reward = (2.0 * grab + 6.0 * in_place) * quat
    success = f.qpos[:, f.c["nail_qpos_adr"]] > 0.09
    reward = torch.where(success & (reward > 5.0), torch.full_like(reward, 10.0), reward)
    return terms(reward, success, quat, grab >= 0.5, grab, in_place, 0.0)


def faucet_close(f: Frame) -> dict:
    obj, target = f.obs[:, 4:7], f.c["_target_pos"]
    radius = 0.07  # SawyerFaucetCloseEnvV3._target_radius
    target_to_obj = norm(obj - target)
    target_to_obj_init = norm(f.c["obj_init_pos"] - target)
    in_place = tolerance(target_to_obj, 0.0, radius, (target_to_obj_init - radius).abs(), "long_tail")
    tcp_to_obj = norm(obj - f.tcp)
    tcp_to_obj_init = norm(f.c["obj_init_pos"] - f.c["init_tcp"])
    reach = tolerance(tcp_to_obj, 0.0, 0.01, (tcp_to_obj_init - 0.01).abs(), "gaussian")
    reward = (2 * reach + 3 * in_place) * 2
    reward = torch.where(target_to_obj <= radius, torch.full_like(reward, 10.0), reward)
    return terms(reward, target_to_obj <= 0.07, tcp_to_obj <= 0.01, 1.0, reach, in_place, target_to_obj)


def peg_unplug_side(f: Frame) -> dict:
    obj, target, obj_init = f.obs[:, 4:7], f.c["_target_pos"], f.c["obj_init_pos"]
    tcp_opened = f.obs[:, 3]
    tcp_to_obj = norm(obj - f.tcp)
    obj_to_target = norm(obj - target)
    grasped = caging(
        f, obj, obj_radius=0.025, pad_success_thresh=0.05, xz_thresh=0.005, desired_gripper_effort=0.8
    )
    in_place = tolerance(obj_to_target, 0.0, 0.05, norm(obj_init - target), "long_tail")
    grasp_success = (tcp_opened > 0.5) & (obj[:, 0] - obj_init[:, 0] > 0.015)
    reward = 2 * grasped
    reward = torch.where(grasp_success & (tcp_to_obj < 0.035), 1 + 2 * grasped + 5 * in_place, reward)
    reward = torch.where(obj_to_target <= 0.05, torch.full_like(reward, 10.0), reward)
    return terms(
        reward, obj_to_target <= 0.07, tcp_to_obj <= 0.03, grasp_success, grasped, in_place, obj_to_target
    )


def push_wall(f: Frame) -> dict:
    obj, target, obj_init = f.obs[:, 4:7], f.c["_target_pos"], f.c["obj_init_pos"]
    tcp_opened = f.obs[:, 3]
    midpoint = torch.stack(
        [torch.full_like(obj[:, 2], -0.05), torch.full_like(obj[:, 2], 0.77), obj[:, 2]], dim=1
    )
    tcp_to_obj = norm(obj - f.tcp)
    scaling = obj.new_tensor([3.0, 1.0, 1.0])
    obj_to_mid = norm((obj - midpoint) * scaling)
    obj_to_mid_init = norm((obj_init - midpoint) * scaling)
    obj_to_target = norm(obj - target)
    obj_to_target_init = norm(obj_init - target)
    part1 = tolerance(obj_to_mid, 0.0, 0.05, obj_to_mid_init, "long_tail")
    part2 = tolerance(obj_to_target, 0.0, 0.05, obj_to_target_init, "long_tail")
    grasped = caging(f, obj, obj_radius=0.015, pad_success_thresh=0.05, xz_thresh=0.005)
    reward = 2 * grasped
    near = (tcp_to_obj < 0.02) & (tcp_opened > 0)
    reward = torch.where(near, 2.0 * grasped + 1.0 + 4.0 * part1, reward)
    reward = torch.where(near & (obj[:, 1] > 0.75), 2 * grasped + 1.0 + 4.0 + 3.0 * part2, reward)
    reward = torch.where(obj_to_target < 0.05, torch.full_like(reward, 10.0), reward)
    grasp_success = f.touching & (tcp_opened > 0) & (obj[:, 2] - 0.02 > obj_init[:, 2])
    return terms(
        reward, obj_to_target <= 0.07, tcp_to_obj <= 0.03, grasp_success, grasped, part2, obj_to_target
    )


def window_close(f: Frame) -> dict:
    radius = 0.05  # SawyerWindowCloseEnvV3.TARGET_RADIUS
    obj, target, handle_init = f.sites["handleCloseStart"], f.c["_target_pos"], f.c["window_handle_pos_init"]
    target_to_obj = (obj[:, 0] - target[:, 0]).abs()
    target_to_obj_init = (handle_init[:, 0] - target[:, 0]).abs()
    in_place = tolerance(target_to_obj, 0.0, radius, (target_to_obj_init - radius).abs(), "long_tail")
    tcp_to_obj = norm(obj - f.tcp)
    tcp_to_obj_init = norm(handle_init - f.c["init_tcp"])
    reach = tolerance(tcp_to_obj, 0.0, 0.02, (tcp_to_obj_init - 0.02).abs(), "gaussian")
    reward = 10 * hamacher(reach, in_place)
    return terms(reward, target_to_obj <= radius, tcp_to_obj <= 0.05, 1.0, reach, in_place, target_to_obj)


def handle_press_side(f: Frame) -> dict:
    radius = 0.02  # SawyerHandlePressSideEnvV3.TARGET_RADIUS
    obj, target, handle_init = f.sites["handleStart"], f.c["_target_pos"], f.c["_handle_init_pos"]
    target_to_obj = (obj[:, 2] - target[:, 2]).abs()
    target_to_obj_init = (handle_init[:, 2] - target[:, 2]).abs()
    in_place = tolerance(target_to_obj, 0.0, radius, (target_to_obj_init - radius).abs(), "long_tail")
    tcp_to_obj = norm(obj - f.tcp)
    tcp_to_obj_init = norm(handle_init - f.c["init_tcp"])
    reach = tolerance(tcp_to_obj, 0.0, 0.02, (tcp_to_obj_init - 0.02).abs(), "long_tail")
    reward = hamacher(reach, in_place)
    reward = 10 * torch.where(target_to_obj <= radius, torch.ones_like(reward), reward)
    return terms(reward, target_to_obj <= radius, tcp_to_obj <= 0.05, 1.0, reach, in_place, target_to_obj)


def stick_pull(f: Frame) -> dict:
    radius = 0.05
    stick, handle, end = f.obs[:, 4:7], f.obs[:, 11:14], f.sites["stick_end"]
    target, obj_init, stick_init = f.c["_target_pos"], f.c["obj_init_pos"], f.c["stick_init_pos"]
    offset = stick.new_tensor([0.05, 0.0, 0.0])
    container, container_init = handle + offset, obj_init + offset
    tcp_opened = f.obs[:, 3]
    tcp_to_stick = norm(stick - f.tcp)
    handle_to_target = norm(handle - target)
    yz = stick.new_tensor([1.0, 1.0, 2.0])
    in_place = tolerance(
        norm((stick - container) * yz), 0.0, radius, norm((stick_init - container_init) * yz), "long_tail"
    )
    in_place_2 = tolerance(norm(stick - target), 0.0, radius, norm(stick_init - target), "long_tail")
    container_to_target = norm(container - target)
    container_in_place = tolerance(container_to_target, 0.0, radius, norm(obj_init - target), "long_tail")
    grasped = caging(f, stick, obj_radius=0.014, pad_success_thresh=0.05, xz_thresh=0.01)
    grasp = (tcp_to_stick < 0.02) & (tcp_opened > 0) & (stick[:, 2] - 0.01 > stick_init[:, 2])
    grasped = torch.where(grasp, torch.ones_like(grasped), grasped)
    both = hamacher(grasped, in_place)
    inserted = (end[:, 0] >= handle[:, 0]) & ((end[:, 1] - handle[:, 1]).abs() <= 0.040)
    inserted &= (end[:, 2] - handle[:, 2]).abs() <= 0.060
    reward = torch.where(grasp, 1.0 + both + 5.0 * in_place, both)
    reward = torch.where(
        grasp & inserted, 1.0 + both + 5.0 + 2.0 * in_place_2 + 1.0 * container_in_place, reward
    )
    reward = torch.where(grasp & inserted & (handle_to_target <= 0.12), torch.full_like(reward, 10.0), reward)
    success = (norm(handle - target) <= 0.12) & inserted
    info_grasp = f.touching & (tcp_opened > 0) & (stick[:, 2] - 0.02 > obj_init[:, 2])
    return terms(reward, success, tcp_to_stick <= 0.03, info_grasp, grasped, in_place, handle_to_target)


@dataclass(frozen=True)
class TaskCode:
    """One task's reads of the physics (Meta-World's `_get_pos_objects` / `_get_quat_objects`), the episode's
    constants it keeps, and its batched reward."""

    # (kind, name) of each object position in the observation: "body" xpos, "site" xpos, "geom" xpos
    positions: tuple[tuple[str, str], ...]
    # (kind, name) of each object orientation: "body" xquat, "body_mat" / "geom_mat" (scipy's quaternion of the
    # xmat, x-y-z-w, as Meta-World computes it), "zero" (4 zeros)
    quats: tuple[tuple[str, str], ...]
    constants: tuple[str, ...]
    reward: Callable[[Frame], dict]
    # sites the reward reads beyond the observation's
    sites: tuple[str, ...] = ()
    # the info's grasp_success reads the pads' contact forces on the main object (needs mj_forward)
    needs_contacts: bool = False
    # added to the first object position (faucet-close's handle is 1 cm above its site)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


COMMON = ("_target_pos", "obj_init_pos", "init_tcp")
TASKS: dict[str, TaskCode] = {
    "hammer-v3": TaskCode((("body", "hammer"), ("body", "nail_link")), (("body", "hammer"), ("body", "nail_link")),
                          COMMON, hammer),
    "faucet-close-v3": TaskCode((("site", "handleStartClose"),), (("body", "faucetBase"),), COMMON, faucet_close,
                                offset=(0.0, 0.0, -0.01)),
    "peg-unplug-side-v3": TaskCode((("site", "pegEnd"),), (("body", "plug1"),), COMMON, peg_unplug_side),
    "push-wall-v3": TaskCode((("geom", "objGeom"),), (("geom_mat", "objGeom"),), COMMON, push_wall,
                             needs_contacts=True),
    "window-close-v3": TaskCode((("site", "handleCloseStart"),), (("zero", ""),),
                                (*COMMON, "window_handle_pos_init"), window_close, sites=("handleCloseStart",)),
    "handle-press-side-v3": TaskCode((("site", "handleStart"),), (("zero", ""),), (*COMMON, "_handle_init_pos"),
                                     handle_press_side, sites=("handleStart",)),
    "stick-pull-v3": TaskCode((("body", "stick"), ("site", "insertion")), (("body_mat", "stick"), ("zero", "")),
                              (*COMMON, "stick_init_pos"), stick_pull, sites=("stick_end",), needs_contacts=True),
}  # fmt: skip


# the bodies, sites of every task's reads: the hand, the fingers' claws and pads, the two fingertip sites (tcp_center)
HAND_BODIES = ("hand", "rightclaw", "leftclaw", "leftpad", "rightpad")
TCP_SITES = ("rightEndEffector", "leftEndEffector")


def task_reads(code: TaskCode) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
    """The bodies, sites and geoms whose poses the task code reads, in a fixed order."""
    bodies, sites, geoms = list(HAND_BODIES), list(TCP_SITES), []
    for kind, name in (*code.positions, *code.quats):
        target = {"body": bodies, "body_mat": bodies, "site": sites, "geom": geoms, "geom_mat": geoms}.get(
            kind
        )
        if target is not None and name not in target:
            target.append(name)
    sites += [s_ for s_ in code.sites if s_ not in sites]
    return tuple(bodies), tuple(sites), tuple(geoms)
