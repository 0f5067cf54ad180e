"""Behaviours as named reward terms: each term is a pure function of the batched BodyState.

A behaviour is a set of weights over these terms (conf/behavior/*.yaml); the environment reports each
weighted term separately under `("reward_terms", name)` so training can log which term drives learning.
The wiggle and bob constants are the authors' (docs/authors_code.md).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from selfexp.config.behavior import BEHAVIORS, TERM_NAMES, BehaviorConfig, TermParams, behavior
from selfexp.envs.state import DOF_VEL_SCALE, BodyState

__all__ = ["BEHAVIORS", "TERMS", "BehaviorConfig", "TermParams", "behavior", "reward_terms"]


Term = Callable[[BodyState, TermParams], torch.Tensor]


def progress(s: BodyState, p: TermParams) -> torch.Tensor:
    """Potential difference towards the far +x target (forward velocity x 2 at 60 Hz / 120 Hz)."""
    return s.potential - s.prev_potential


def alive(s: BodyState, p: TermParams) -> torch.Tensor:
    """1 per step."""
    return torch.ones_like(s.potential)


def upright(s: BodyState, p: TermParams) -> torch.Tensor:
    """1 while the torso's up axis is within ~21 degrees of vertical."""
    return (s.up_proj > p.upright_threshold).to(s.potential.dtype)


def heading(s: BodyState, p: TermParams) -> torch.Tensor:
    """1 when facing the target, proportional below the threshold."""
    return torch.where(
        s.heading_proj > p.heading_threshold,
        torch.ones_like(s.heading_proj),
        s.heading_proj / p.heading_threshold,
    )


def action_cost(s: BodyState, p: TermParams) -> torch.Tensor:
    """Sum of squared actions."""
    return (s.action**2).sum(-1)


def energy_cost(s: BodyState, p: TermParams) -> torch.Tensor:
    """Sum of |action x scaled joint velocity| (IsaacLab's electricity cost, all motor ratios 1)."""
    return (s.action * s.joint_vel * DOF_VEL_SCALE).abs().sum(-1)


def joint_limit_cost(s: BodyState, p: TermParams) -> torch.Tensor:
    """Number of joints past the limit threshold (IsaacLab counts the upper side only)."""
    return (s.joint_pos_scaled > p.joint_limit_threshold).sum(-1).to(s.potential.dtype)


def _yaw_rate(s: BodyState, p: TermParams) -> torch.Tensor:
    return p.direction * s.angvel_body[:, 2]


def yaw_rate(s: BodyState, p: TermParams) -> torch.Tensor:
    """Body yaw rate in the chosen direction, positive part."""
    return _yaw_rate(s, p).clamp_min(0.0)


def backward_yaw(s: BodyState, p: TermParams) -> torch.Tensor:
    """Body yaw rate against the chosen direction, positive part."""
    return (-_yaw_rate(s, p)).clamp_min(0.0)


def drift(s: BodyState, p: TermParams) -> torch.Tensor:
    """Horizontal speed in the body frame."""
    return torch.linalg.vector_norm(s.linvel_body[:, 0:2], dim=-1)


def jerk(s: BodyState, p: TermParams) -> torch.Tensor:
    """Squared norm of the change in action since the previous step."""
    return ((s.action - s.prev_action) ** 2).sum(-1)


def streak(s: BodyState, p: TermParams) -> torch.Tensor:
    """Seconds of uninterrupted wiggle in the chosen direction, capped."""
    return s.yaw_streak_s.clamp_max(p.streak_cap_s)


def upward_velocity(s: BodyState, p: TermParams) -> torch.Tensor:
    """Vertical torso velocity (world frame), positive part."""
    return s.linvel_world[:, 2].clamp_min(0.0)


def update_streak(streak_steps: torch.Tensor, angvel_body: torch.Tensor, p: TermParams) -> torch.Tensor:
    """Authors' streak counter: +1 while yawing the chosen way faster than eps, reset when yawing back."""
    w = p.direction * angvel_body[:, 2]
    return torch.where(w > p.streak_eps, streak_steps + 1, torch.where(w < -p.streak_eps, 0, streak_steps))


# the terms by name (selfexp.config.behavior.TERM_NAMES, what a behaviour's config may weight)
TERMS: dict[str, Term] = {name: globals()[name] for name in TERM_NAMES}


def reward_terms(s: BodyState, cfg: BehaviorConfig) -> dict[str, torch.Tensor]:
    """Each weighted term of the behaviour, (N,) each; their sum is the reward."""
    p = cfg.params
    return {name: w * TERMS[name](s, p) for name, w in cfg.weights.items()}
