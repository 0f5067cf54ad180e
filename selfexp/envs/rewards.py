"""Behaviours as named reward terms: each term is a pure function of the batched BodyState.

A behaviour is a set of weights over these terms (conf/behavior/*.yaml); the environment reports each
weighted term separately under `("reward_terms", name)` so training can log which term drives learning.
The wiggle and bob constants are the authors' (docs/authors_code.md).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
import yaml

from selfexp.envs.state import DOF_VEL_SCALE, BodyState
from selfexp.robots import METAWORLD_TASKS


@dataclass(frozen=True)
class TermParams:
    """Parameters shared by the terms (not weights)."""

    # wiggle direction: +1 counter-clockwise yaw, -1 clockwise
    direction: int = 1
    # yaw rate (rad/s) above which a step extends the wiggle streak; below -eps resets it
    streak_eps: float = 0.1
    # streak length cap (s)
    streak_cap_s: float = 200.0
    # IsaacLab: up bonus when the up projection exceeds this
    upright_threshold: float = 0.93
    # IsaacLab: full heading reward above this projection, linear below
    heading_threshold: float = 0.8
    # IsaacLab: a joint counts as at its limit above this normalised position
    joint_limit_threshold: float = 0.98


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


TERMS: dict[str, Term] = {
    "progress": progress,
    "alive": alive,
    "upright": upright,
    "heading": heading,
    "action_cost": action_cost,
    "energy_cost": energy_cost,
    "joint_limit_cost": joint_limit_cost,
    "yaw_rate": yaw_rate,
    "backward_yaw": backward_yaw,
    "drift": drift,
    "jerk": jerk,
    "streak": streak,
    "upward_velocity": upward_velocity,
}


@dataclass
class BehaviorConfig:
    """A behaviour: weights over the named reward terms, and the terms' parameters."""

    name: str = "walk"
    # term name -> weight (the sign is in the weight: costs have negative weights)
    weights: dict[str, float] = field(default_factory=dict)
    direction: int = 1
    streak_eps: float = 0.1
    streak_cap_s: float = 200.0
    # reward given on the step a world falls, when fall termination is on (IsaacLab's death cost)
    fall_reward: float = -2.0
    # a Meta-World v3 task id (robot=sawyer): the reward is Meta-World's own, so no terms are weighted
    metaworld_task: str | None = None

    def __post_init__(self) -> None:
        if self.metaworld_task is not None:
            tasks = sorted(METAWORLD_TASKS.values())
            if self.metaworld_task not in tasks:
                raise ValueError(
                    f"behavior {self.name!r}: metaworld_task={self.metaworld_task!r}; choose one of {', '.join(tasks)}"
                )
            if self.weights:
                raise ValueError(
                    f"behavior {self.name!r}: weights {sorted(self.weights)} given for Meta-World task "
                    f"{self.metaworld_task}, whose reward is Meta-World's own; leave weights empty"
                )
            return
        unknown = sorted(set(self.weights) - set(TERMS))
        if unknown:
            raise ValueError(
                f"behavior {self.name!r}: unknown reward term(s) {unknown}; valid terms: {', '.join(TERMS)}"
            )
        if not self.weights:
            raise ValueError(f"behavior {self.name!r}: no reward terms weighted")
        if self.direction not in (1, -1):
            raise ValueError(f"behavior {self.name!r}: direction must be +1 or -1, got {self.direction}")

    @property
    def params(self) -> TermParams:
        return TermParams(
            direction=self.direction, streak_eps=self.streak_eps, streak_cap_s=self.streak_cap_s
        )


# the built-in legged behaviours, in the curriculum's order: their weights and parameters are conf/behavior/<name>.yaml
# (what the training app composes), read here for make_env's named behaviours
BUILTIN = ("walk", "wiggle", "bob")
BEHAVIOR_CONF = Path(__file__).resolve().parents[2] / "conf" / "behavior"


def _load_behavior(name: str) -> BehaviorConfig:
    """conf/behavior/<name>.yaml as a BehaviorConfig, checked against its schema as the training app does."""
    from omegaconf import OmegaConf

    path = BEHAVIOR_CONF / f"{name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: the built-in behaviour's config is missing (selfexp runs from its source tree)"
        )
    data = yaml.safe_load(path.read_text())
    data.pop("defaults", None)
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(BehaviorConfig), data))


BEHAVIORS: dict[str, BehaviorConfig] = {name: _load_behavior(name) for name in BUILTIN}


def behavior(name: str) -> BehaviorConfig:
    """The built-in behaviour of that name."""
    if name not in BEHAVIORS:
        raise ValueError(f"unknown behavior {name!r}; choose one of {', '.join(BEHAVIORS)}")
    return BEHAVIORS[name]


def reward_terms(s: BodyState, cfg: BehaviorConfig) -> dict[str, torch.Tensor]:
    """Each weighted term of the behaviour, (N,) each; their sum is the reward."""
    p = cfg.params
    return {name: w * TERMS[name](s, p) for name, w in cfg.weights.items()}
