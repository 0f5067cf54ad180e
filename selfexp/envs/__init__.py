"""Robots x behaviours as one batched TorchRL environment: `make_env(robot, behavior, num_envs, seed)`.

The legged robots step in selfexp's batched MuJoCo env (MuJoCo C, or MJX with backend="mjx"); the Sawyer arm
(robot=sawyer) in Meta-World's own task envs behind the same interface (selfexp.envs.metaworld)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from selfexp.config.behavior import METAWORLD_TASKS
from selfexp.envs.batched import BatchedMujocoEnv
from selfexp.envs.contract import RobotEnv
from selfexp.envs.env_config import BEHAVIOR_KEYS, ENV_KEYS, EnvConfig
from selfexp.envs.metaworld import MetaWorldEnv
from selfexp.envs.mjx_backend import MjxBatchedEnv
from selfexp.envs.rewards import BEHAVIORS, TERMS, BehaviorConfig, behavior
from selfexp.robot_kinds import check_backend, robot_kind

__all__ = [
    "BEHAVIORS",
    "TERMS",
    "BatchedMetaWorldEnv",
    "BatchedMujocoEnv",
    "BehaviorConfig",
    "EnvConfig",
    "MetaWorldEnv",
    "MjxBatchedEnv",
    "RobotEnv",
    "deterministic_rollout",
    "make_env",
]


def __getattr__(name: str) -> Any:
    # the arm's batched env imports Meta-World (37 MB, the arm only) on first use, so the legged robots run
    # where it is not installed (the GPU image's wheelhouse, requirements/gpu-image.txt)
    if name == "BatchedMetaWorldEnv":
        from selfexp.envs.metaworld_batched import BatchedMetaWorldEnv

        return BatchedMetaWorldEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_env(
    robot: str,
    behavior: str | BehaviorConfig,
    num_envs: int = 1,
    seed: int = 0,
    **overrides: Any,
) -> RobotEnv:
    """A batched env of `num_envs` worlds; overrides set EnvConfig fields (e.g. max_episode_steps=200)
    or BehaviorConfig fields of a built-in behaviour (e.g. direction=-1, weights={...})."""
    kind = robot_kind(robot)
    env_kw = {k: v for k, v in overrides.items() if k in ENV_KEYS}
    beh_kw = {k: v for k, v in overrides.items() if k in BEHAVIOR_KEYS}
    unknown = sorted(set(overrides) - set(env_kw) - set(beh_kw))
    if unknown:
        raise ValueError(
            f"make_env: unknown option(s) {unknown}; environment options: {', '.join(sorted(ENV_KEYS))}; "
            f"behaviour options: {', '.join(sorted(BEHAVIOR_KEYS))}"
        )
    beh = behavior if isinstance(behavior, BehaviorConfig) else _named_behavior(behavior)
    if beh_kw:
        beh = dataclasses.replace(beh, **beh_kw)
    if kind.metaworld_tasks != (beh.metaworld_task is not None):
        what = "Meta-World tasks" if kind.metaworld_tasks else "behaviours without metaworld_task"
        raise ValueError(
            f"behavior {beh.name!r} is not for robot {robot!r}, which trains on {what} "
            f"(Meta-World behaviours: {', '.join(METAWORLD_TASKS)})"
        )
    if kind.metaworld_tasks:
        return _make_metaworld_env(robot, beh, num_envs, seed, env_kw)
    cfg = EnvConfig(robot=robot, num_envs=num_envs, **env_kw)
    return (MjxBatchedEnv if cfg.backend == "mjx" else BatchedMujocoEnv)(cfg, beh, seed=seed)


_builtin_behavior = behavior


def _named_behavior(name: str) -> BehaviorConfig:
    """A built-in legged behaviour, or a Meta-World task by its behaviour name (hammer, faucet_close, ...)."""
    if name in METAWORLD_TASKS:
        return BehaviorConfig(name=name, metaworld_task=METAWORLD_TASKS[name])
    return _builtin_behavior(name)


def _make_metaworld_env(
    robot: str, beh: BehaviorConfig, num_envs: int, seed: int, env_kw: dict
) -> MetaWorldEnv:
    """The arm's env. Of the legged env's options, those that would change it are refused; the others have
    nothing to act on (Meta-World places objects and goals itself, steps on one thread, has no torch maths to
    compile), so the runner may pass them as it does for every robot."""
    refused = {
        "terminate_on_fall": False,
        "xml_path": None,
        "substeps": None,
        "target_distance": None,
        "cone": None,
    }
    for key, allowed in refused.items():
        if key in env_kw and env_kw[key] != allowed:
            ok = "it is Meta-World's" if allowed is None else f"only {allowed}"
            raise ValueError(f"robot {robot!r}: {key}={env_kw[key]!r} is not an option ({ok})")
    backend = env_kw.get("backend", "mujoco")
    check_backend("backend", backend, robot)
    used = {k: v for k, v in env_kw.items() if k in ("max_episode_steps", "device")}
    if backend == "batched":
        from selfexp.envs.metaworld_batched import BatchedMetaWorldEnv

        return BatchedMetaWorldEnv(beh.metaworld_task, num_envs=num_envs, seed=seed, **used)
    return MetaWorldEnv(beh.metaworld_task, num_envs=num_envs, seed=seed, **used)


@torch.no_grad()
def deterministic_rollout(env: RobotEnv, policy, num_steps: int, seed: int) -> dict[str, np.ndarray]:
    """Roll out `policy.act_deterministic` from a seeded reset; returns the pre-action observations,
    joint angles (rad), actions and rewards of every world, stacked as (T, N, ...) -> squeezed for N=1."""
    env.set_seed(seed)
    td = env.reset()
    obs, joints, actions, rewards, dones = [], [], [], [], []
    for _ in range(num_steps):
        o = td.get("observation")
        obs.append(o.clone())
        joints.append(td.get("joint_pos").clone())
        a = policy.act_deterministic(o)
        actions.append(a.clone())
        td.set("action", a)
        td, td_next = env.step_and_maybe_reset(td)
        rewards.append(td.get(("next", "reward")).squeeze(-1).clone())
        dones.append(td.get(("next", "done")).squeeze(-1).clone())
        td = td_next
    out = {
        "observations": torch.stack(obs),
        "joint_pos": torch.stack(joints),
        "actions": torch.stack(actions),
        "rewards": torch.stack(rewards),
        "dones": torch.stack(dones),
    }
    squeeze = env.num_envs == 1
    return {k: (v[:, 0] if squeeze else v).cpu().numpy() for k, v in out.items()}
