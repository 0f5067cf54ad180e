"""The seven Meta-World v3 tasks with their task code batched in torch (robot=sawyer, robot.backend=batched).

`MetaWorldEnv` steps Meta-World's own envs one after the other: physics is a quarter of a step there, the rest is
each task's Python reward and observation. `BatchedMetaWorldEnv` keeps Meta-World's envs for the physics and the
resets (placements, hand reset, the task's initial positions) and does the rest for all worlds at once:

1. the hand's mocap move and the gripper's controls, as Meta-World's `set_xyz_action` computes them;
2. each world's 5 substeps and Meta-World's `mj_forward` after them on its own MjData, the worlds split into slices
   over the allowed cores (this process and worker processes, which write the poses into shared memory);
3. the observation (frame stack, clipping to the observation space) and each task's v2 reward, success flag and
   info terms as batched torch functions, in float64 as Meta-World computes them (below).

Why not `mujoco.rollout`: it neither takes the constraint solver's warm start from the data nor returns it, so
every control step would start cold; contact-rich tasks then leave Meta-World's trajectories (1e-3 within 200
steps in peg-unplug-side). `tests/test_metaworld_batched.py` replays trajectories of Meta-World's own envs (its
scripted expert policies, so that grasps and successes happen, and random actions, across resets) and requires
observations, rewards, success flags and info terms to equal Meta-World's within 1e-6 at every step.
Speed: docs/metaworld.md.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import shared_memory

import mujoco
import numpy as np
import torch
from metaworld.sawyer_xyz_env import SawyerXYZEnv
from scipy.spatial.transform import Rotation
from tensordict import TensorDictBase

from selfexp.envs.metaworld import EPISODE_STEPS, INFO_TERMS, MetaWorldEnv
from selfexp.robots import SAWYER_ARM_JOINTS

F64 = torch.float64
# Meta-World's frame skip (SawyerXYZEnv(frame_skip=5))
FRAME_SKIP = 5
# the hand's fixed orientation (SawyerXYZEnv.set_xyz_action)
MOCAP_QUAT = np.array([1.0, 0.0, 1.0, 0.0])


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


def _names(code: TaskCode) -> tuple[tuple[str, ...], tuple[str, ...], tuple[str, ...]]:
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


def _layout(task: str, n: int, nq: int) -> dict[str, tuple[tuple[int, ...], str]]:
    """Shape and dtype of every array the worlds write for the task code (rows = worlds)."""
    bodies, sites, geoms = _names(TASKS[task])
    nb, ns, ng = len(bodies), len(sites), len(geoms)
    return {
        "action": ((n, 4), "float32"),
        "body_pos": ((n, nb, 3), "float64"),
        "body_quat": ((n, nb, 4), "float64"),
        "body_mat": ((n, nb, 9), "float64"),
        "site_pos": ((n, ns, 3), "float64"),
        "geom_pos": ((n, max(ng, 1), 3), "float64"),
        "geom_mat": ((n, max(ng, 1), 9), "float64"),
        "qpos": ((n, nq), "float64"),
        "touching": ((n,), "bool"),
        "joint_pos": ((n, 7), "float64"),
    }


class _Worlds:
    """Meta-World's envs of the worlds [lo, hi) of a batched env: their resets and their physics, exactly as
    Meta-World steps them, writing the poses the task code reads into the env's shared arrays (`out`)."""

    def __init__(self, task: str, seed: int, lo: int, hi: int, out: dict[str, np.ndarray], worlds=None):
        from selfexp.envs.metaworld import task_benchmark, task_world, world_seed

        if worlds is None:
            mt1 = task_benchmark(task, seed)
            worlds = [task_world(mt1, task, world_seed(seed, i)) for i in range(lo, hi)]
        self.worlds, self.lo, self.hi, self.out = worlds, lo, hi, out
        self.code = TASKS[task]
        w0 = worlds[0]
        m = w0.model
        if w0.reward_function_version != "v2" or w0.frame_skip != FRAME_SKIP:
            raise ValueError(
                f"{task}: the batched task code is Meta-World's v2 reward with frame skip {FRAME_SKIP}"
            )
        bodies, sites, geoms = _names(self.code)
        self.bodies = np.array([m.body(b).id for b in bodies])
        self.sites = np.array([m.site(s_).id for s_ in sites])
        self.geoms = np.array([m.geom(g).id for g in geoms] or [0])
        self.arm = np.array([m.jnt_qposadr[m.joint(j).id] for j in SAWYER_ARM_JOINTS])
        self.action_scale = np.float32(w0.action_scale)  # float32 maths on a float32 action, as Meta-World's
        self.mocap_low, self.mocap_high = np.asarray(w0.mocap_low), np.asarray(w0.mocap_high)
        self.mocap = np.zeros((hi - lo, 3))
        if self.code.needs_contacts:
            self.pads = (m.geom("leftpad_geom").id, m.geom("rightpad_geom").id)
            self.main_geom = w0._get_id_main_object()

    def seed(self, seed: int) -> None:
        from selfexp.envs.metaworld import world_seed

        for i, w in zip(range(self.lo, self.hi), self.worlds, strict=True):
            w.seed(world_seed(seed, i))

    def reset(self, i: int) -> dict:
        """SawyerXYZEnv.reset of world i without the physics that Meta-World throws away.

        Meta-World's reset runs the task's reset_model twice: once from the episode's last state, then again
        after gymnasium's mj_resetData. The first run's hand reset (250 substeps, half of a reset's cost) is
        wiped by mj_resetData; what survives of the first run (its placement draw and the model writes made from
        it) does not depend on that physics, so it is skipped. The exactness test covers resets."""
        w = self.worlds[i - self.lo]
        w.curr_path_length = 0
        # an instance attribute shadows the task's method in the first run only (some tasks read init_tcp there;
        # the second run sets it from the real hand reset)
        w._reset_hand = lambda steps=50: setattr(w, "init_tcp", w.tcp_center)
        try:
            w.reset_model()
        finally:
            del w._reset_hand
        obs, _ = super(SawyerXYZEnv, w).reset()
        w._prev_obs = obs[:18].copy()
        obs[18:36] = w._prev_obs
        self.mocap[i - self.lo] = w.data.mocap_pos[0]
        self._write(i, w.data)
        consts = {k: np.asarray(getattr(w, k), dtype=np.float64) for k in self.code.constants}
        return {"obs": obs.astype(np.float64), "prev": w._prev_obs.astype(np.float64), "constants": consts}

    def step(self) -> None:
        """Meta-World's set_xyz_action and do_simulation for each world, then its mj_forward.

        The substeps run on each world's own MjData, one world after the other. `mujoco.rollout` would run them
        on threads, but it neither takes the constraint solver's warm start (qacc_warmstart) from the data nor
        returns it, and Meta-World's trajectories depend on it: started cold at every step, contact-rich tasks
        drift from Meta-World's by ~1e-3 within 200 steps (peg-unplug-side), and so does skipping the mj_forward
        (it refreshes the warm start). Other cores step other slices in worker processes."""
        lo, hi = self.lo, self.hi
        a = self.out["action"][lo:hi]
        self.mocap = np.clip(self.mocap + a[:, :3] * self.action_scale, self.mocap_low, self.mocap_high)
        for k, w in enumerate(self.worlds):
            m, d = w.model, w.data
            d.mocap_pos[0] = self.mocap[k]
            d.mocap_quat[0] = MOCAP_QUAT
            d.ctrl[0], d.ctrl[1] = a[k, 3], -a[k, 3]
            mujoco.mj_step(m, d, nstep=FRAME_SKIP)
            mujoco.mj_forward(m, d)
            w.curr_path_length += 1
            self._write(lo + k, d)

    def _write(self, i: int, d: mujoco.MjData) -> None:
        o, b, g = self.out, self.bodies, self.geoms
        o["body_pos"][i] = d.xpos[b]
        o["body_quat"][i] = d.xquat[b]
        o["body_mat"][i] = d.xmat[b]
        o["site_pos"][i] = d.site_xpos[self.sites]
        o["geom_pos"][i] = d.geom_xpos[g]
        o["geom_mat"][i] = d.geom_xmat[g]
        o["qpos"][i] = d.qpos
        o["joint_pos"][i] = d.qpos[self.arm]
        if self.code.needs_contacts:
            o["touching"][i] = self._touching(d)

    def _touching(self, d: mujoco.MjData) -> bool:
        """SawyerXYZEnv.touching_object of the main object: both pads' summed contact forces on it are > 0."""
        con = d.contact
        geoms, adr = con.geom[: d.ncon], con.efc_address[: d.ncon]
        on_obj = (geoms == self.main_geom).any(axis=1)
        forces = [d.efc_force[adr[on_obj & (geoms == pad).any(axis=1)]].sum() for pad in self.pads]
        return bool(forces[0] > 0 and forces[1] > 0)


def _attach(
    names: dict[str, str], layout: dict
) -> tuple[list[shared_memory.SharedMemory], dict[str, np.ndarray]]:
    blocks = {k: shared_memory.SharedMemory(name=names[k]) for k in layout}
    arrays = {k: np.ndarray(shape, dtype=dt, buffer=blocks[k].buf) for k, (shape, dt) in layout.items()}
    return list(blocks.values()), arrays


def _serve(conn, task: str, seed: int, lo: int, hi: int, names: dict[str, str], layout: dict) -> None:
    """A worker process: the worlds [lo, hi), driven by the env through `conn` (step, reset, seed, close)."""
    try:
        blocks, out = _attach(names, layout)
        worlds = _Worlds(task, seed, lo, hi, out)
        conn.send(("ok", None))
    except Exception as e:  # noqa: BLE001 - reported to the env, which raises it in one line
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    while True:
        try:
            cmd, arg = conn.recv()
        except EOFError:
            break
        if cmd == "close":
            break
        try:
            if cmd == "step":
                worlds.step()
                conn.send(("ok", None))
            elif cmd == "reset":
                conn.send(("ok", [worlds.reset(i) for i in arg]))
            elif cmd == "seed":
                worlds.seed(arg)
                conn.send(("ok", None))
        except Exception as e:  # noqa: BLE001
            conn.send(("error", f"{type(e).__name__}: {e}"))
    for w in worlds.worlds:
        w.close()
    del out
    for b in blocks:
        b.close()


class BatchedMetaWorldEnv(MetaWorldEnv):
    """N worlds of one Meta-World task, robot.backend=batched: the task code in batched torch, the physics of
    slices of worlds on every allowed core (this process and `cores - 1` worker processes).

    Same specs, seeds, placements and results as MetaWorldEnv (tests/test_metaworld_batched.py)."""

    def __init__(
        self,
        task: str,
        num_envs: int = 1,
        seed: int = 0,
        max_episode_steps: int = EPISODE_STEPS,
        device: str = "cpu",
        workers: int | None = None,
    ):
        if task not in TASKS:
            raise ValueError(f"Meta-World task {task!r}: choose one of {', '.join(sorted(TASKS))}")
        cores = len(os.sched_getaffinity(0))
        self._nworkers = max(0, min(cores - 1 if workers is None else workers, num_envs - 1))
        bounds = np.linspace(0, num_envs, self._nworkers + 2).round().astype(int)
        self._slices = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self._conns, self._procs, self._blocks = [], [], []
        super().__init__(
            task, num_envs=num_envs, seed=seed, max_episode_steps=max_episode_steps, device=device
        )
        n = self.num_envs
        self.code = TASKS[task]
        m = self._worlds[0].model
        layout = _layout(task, n, m.nq)
        for k, (shape, dt) in layout.items():
            size = max(1, int(np.prod(shape)) * np.dtype(dt).itemsize)
            self._blocks.append((k, shared_memory.SharedMemory(create=True, size=size)))
        names = {k: b.name for k, b in self._blocks}
        self._out = {k: np.ndarray(shape, dtype=dt, buffer=dict(self._blocks)[k].buf) for k, (shape, dt) in
                     layout.items()}  # fmt: skip
        self._local = _Worlds(task, seed, *self._slices[0], self._out, worlds=self._worlds)
        ctx = mp.get_context("spawn")
        try:
            for lo, hi in self._slices[1:]:
                parent, child = ctx.Pipe()
                proc = ctx.Process(
                    target=_serve, args=(child, task, seed, lo, hi, names, layout), daemon=True
                )
                proc.start()
                child.close()  # the worker's end: a worker that dies then reads as EOF here
                self._conns.append(parent)
                self._procs.append(proc)
            for conn, sl in zip(self._conns, self._slices[1:], strict=True):
                self._answer(conn, sl)
        except BaseException:
            self.close(raise_if_closed=False)
            raise
        bodies, sites, geoms = _names(self.code)
        self._body = {b: j for j, b in enumerate(bodies)}
        self._site = {s_: j for j, s_ in enumerate(sites)}
        self._geom = {g: j for j, g in enumerate(geoms)}
        self._prev = torch.zeros(n, 18, dtype=F64)
        self._const = {k: torch.zeros(n, 3, dtype=F64) for k in self.code.constants}
        if task == "hammer-v3":
            self._const["nail_qpos_adr"] = torch.tensor(int(m.jnt_qposadr[m.joint("NailSlideJoint").id]))
        space = self._worlds[0].sawyer_observation_space
        self._obs_low, self._obs_high = torch.from_numpy(space.low), torch.from_numpy(space.high)
        self._offset = torch.tensor(self.code.offset, dtype=F64)
        self.set_seed(seed)

    # ----------------------------------------------------------------- the worlds of this process and the workers
    def _own_worlds(self, n: int) -> range:
        return range(*self._slices[0])

    def _ask(self, message: tuple, which=None) -> None:
        """Send `message` to every worker (or to those of `which`: their indices)."""
        for k, (conn, sl) in enumerate(zip(self._conns, self._slices[1:], strict=True)):
            if which is None or k in which:
                try:
                    conn.send(message)
                except (BrokenPipeError, OSError):
                    raise RuntimeError(
                        f"the Meta-World worker of worlds {sl[0]}-{sl[1] - 1} exited"
                    ) from None

    def _answer(self, conn, sl: tuple[int, int]):
        try:
            status, value = conn.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"the Meta-World worker of worlds {sl[0]}-{sl[1] - 1} exited") from None
        if status == "error":
            raise RuntimeError(f"the Meta-World worker of worlds {sl[0]}-{sl[1] - 1} failed: {value}")
        return value

    def _set_seed(self, seed: int | None) -> None:
        base = 0 if seed is None else int(seed)
        if not hasattr(
            self, "_local"
        ):  # MetaWorldEnv.__init__ seeds before the workers exist; set again below
            return
        self._ask(("seed", base))
        self._local.seed(base)
        for conn, sl in zip(self._conns, self._slices[1:], strict=True):
            self._answer(conn, sl)

    def _reset_worlds(self, idx: list[int]) -> None:
        remote = [[i for i in idx if lo <= i < hi] for lo, hi in self._slices[1:]]
        for k, ids in enumerate(remote):
            if ids:
                self._ask(("reset", ids), which={k})
        results = {i: self._local.reset(i) for i in idx if i < self._slices[0][1]}
        for conn, ids, sl in zip(self._conns, remote, self._slices[1:], strict=True):
            if ids:
                results.update(zip(ids, self._answer(conn, sl), strict=True))
        for i, r in results.items():
            self._obs[i] = r["obs"]
            self._prev[i] = torch.from_numpy(r["prev"])
            for k, v in r["constants"].items():
                self._const[k][i] = torch.from_numpy(v)

    def _joint_pos(self) -> torch.Tensor:
        return torch.from_numpy(self._out["joint_pos"].astype(np.float32)).to(self.device)

    # ----------------------------------------------------------------- the batched step
    def _frame(self, a: np.ndarray) -> Frame:
        """What the task code reads after the step (Meta-World's _get_obs, clipped as in its step)."""
        n, o = self.num_envs, self._out
        body = lambda name: torch.from_numpy(o["body_pos"][:, self._body[name]])  # noqa: E731
        site = lambda name: torch.from_numpy(o["site_pos"][:, self._site[name]])  # noqa: E731
        grip = (norm(body("rightclaw") - body("leftclaw")) / 0.1).clamp(0.0, 1.0)
        objects = torch.zeros(n, 14, dtype=F64)
        for j, ((kind, name), (qkind, qname)) in enumerate(
            zip(self.code.positions, self.code.quats, strict=True)
        ):
            if kind == "body":
                pos = body(name)
            elif kind == "site":
                pos = site(name)
            else:
                pos = torch.from_numpy(o["geom_pos"][:, self._geom[name]])
            if j == 0:
                pos = pos + self._offset
            if qkind == "body":
                quat = torch.from_numpy(o["body_quat"][:, self._body[qname]])
            elif qkind == "zero":
                quat = torch.zeros(n, 4, dtype=F64)
            else:
                mats = (
                    o["body_mat"][:, self._body[qname]]
                    if qkind == "body_mat"
                    else o["geom_mat"][:, self._geom[qname]]
                )
                quat = torch.from_numpy(Rotation.from_matrix(mats.reshape(n, 3, 3)).as_quat())
            objects[:, 7 * j : 7 * j + 3], objects[:, 7 * j + 3 : 7 * j + 7] = pos, quat
        curr = torch.cat([body("hand"), grip[:, None], objects], dim=1)
        obs = torch.cat([curr, self._prev, self._const["_target_pos"]], dim=1)
        self._prev = curr
        return Frame(
            obs=torch.minimum(torch.maximum(obs, self._obs_low), self._obs_high),
            action=torch.from_numpy(a.copy()),
            tcp=(site("rightEndEffector") + site("leftEndEffector")) / 2.0,
            left_pad=body("leftpad"),
            right_pad=body("rightpad"),
            sites={s_: site(s_) for s_ in self.code.sites},
            qpos=torch.from_numpy(o["qpos"].copy()),
            touching=torch.from_numpy(o["touching"].copy()) if self.code.needs_contacts else None,
            c=self._const,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = self._checked_action(tensordict.get("action"))
        self._out["action"][:] = a
        self._ask(("step", None))
        self._local.step()
        for conn, sl in zip(self._conns, self._slices[1:], strict=True):
            self._answer(conn, sl)
        frame = self._frame(a)
        out = self.code.reward(frame)
        self._obs[:] = frame.obs.numpy()
        # float64, as Meta-World computes them (what the exactness test compares)
        self.last_obs64, self.last_terms64 = frame.obs, out
        f32 = lambda v: v.to(torch.float32).numpy()  # noqa: E731
        terms = np.stack([f32(out[k].to(F64)) for k in INFO_TERMS])
        return self._step_out(f32(out["reward"]), out["success"].to(torch.bool).numpy(), terms)

    def close(self, *, raise_if_closed: bool = True) -> None:
        for conn in self._conns:
            try:
                conn.send(("close", None))
            except (BrokenPipeError, OSError):
                pass
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        self._conns, self._procs = [], []
        self._out = {}
        for _, b in self._blocks:
            b.close()
            b.unlink()
        self._blocks = []
        if hasattr(self, "_worlds"):
            super().close(raise_if_closed=raise_if_closed)

    @property
    def physics_threads(self) -> int:
        """Slices of worlds step on this many cores (this process and its workers)."""
        return len(self._slices)
