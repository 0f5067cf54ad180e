"""Robots x behaviours as one batched TorchRL environment: `make_env(robot, behavior, num_envs, seed)`."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import torch

from selfexp.envs.batched import BEHAVIOR_KEYS, ENV_KEYS, BatchedMujocoEnv, EnvConfig
from selfexp.envs.rewards import BEHAVIORS, TERMS, BehaviorConfig, behavior
from selfexp.robots import TRAINABLE_ROBOTS

__all__ = [
    "BEHAVIORS",
    "TERMS",
    "BatchedMujocoEnv",
    "BehaviorConfig",
    "EnvConfig",
    "deterministic_rollout",
    "make_env",
]


def make_env(
    robot: str,
    behavior: str | BehaviorConfig,
    num_envs: int = 1,
    seed: int = 0,
    **overrides: Any,
) -> BatchedMujocoEnv:
    """A batched env of `num_envs` worlds; overrides set EnvConfig fields (e.g. max_episode_steps=200)
    or BehaviorConfig fields of a built-in behaviour (e.g. direction=-1, weights={...})."""
    if robot not in TRAINABLE_ROBOTS:
        raise ValueError(f"unknown robot {robot!r}; choose one of {', '.join(TRAINABLE_ROBOTS)}")
    env_kw = {k: v for k, v in overrides.items() if k in ENV_KEYS}
    beh_kw = {k: v for k, v in overrides.items() if k in BEHAVIOR_KEYS}
    unknown = sorted(set(overrides) - set(env_kw) - set(beh_kw))
    if unknown:
        raise ValueError(
            f"make_env: unknown option(s) {unknown}; environment options: {', '.join(sorted(ENV_KEYS))}; "
            f"behaviour options: {', '.join(sorted(BEHAVIOR_KEYS))}"
        )
    beh = behavior if isinstance(behavior, BehaviorConfig) else globals()["_builtin_behavior"](behavior)
    if beh_kw:
        beh = dataclasses.replace(beh, **beh_kw)
    cfg = EnvConfig(robot=robot, num_envs=num_envs, **env_kw)
    return BatchedMujocoEnv(cfg, beh, seed=seed)


_builtin_behavior = behavior


@torch.no_grad()
def deterministic_rollout(env: BatchedMujocoEnv, policy, num_steps: int, seed: int) -> dict[str, np.ndarray]:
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
