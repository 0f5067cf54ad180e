"""A behaviour's config: weights over the named reward terms of selfexp.envs.rewards, and the terms' parameters.

Torch-free, so the training app checks a config (and refuses a bad one) before it loads PyTorch; the terms
themselves are selfexp.envs.rewards' functions of the same names.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import yaml

# the reward terms a behaviour can weight, each a function of that name in selfexp.envs.rewards
TERM_NAMES = (
    "progress",
    "alive",
    "upright",
    "heading",
    "action_cost",
    "energy_cost",
    "joint_limit_cost",
    "yaw_rate",
    "backward_yaw",
    "drift",
    "jerk",
    "streak",
    "upward_velocity",
)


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
        unknown = sorted(set(self.weights) - set(TERM_NAMES))
        if unknown:
            raise ValueError(
                f"behavior {self.name!r}: unknown reward term(s) {unknown}; valid terms: {', '.join(TERM_NAMES)}"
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


def _metaworld_behaviors() -> dict[str, str]:
    """Behaviour name -> Meta-World v3 task id, of every conf/behavior/ file that names a metaworld_task."""
    out = {}
    for path in sorted(BEHAVIOR_CONF.glob("*.yaml")):
        data = yaml.safe_load(path.read_text()) or {}
        if data.get("metaworld_task"):
            out[data.get("name", path.stem)] = data["metaworld_task"]
    return out


# the Meta-World v3 tasks selfexp trains the arm on (Continual World's task sets draw from these), by behaviour
# name: conf/behavior/<name>.yaml is where each lives (selfexp.envs.metaworld_tasks holds each one's batched code)
METAWORLD_TASKS: dict[str, str] = _metaworld_behaviors()


def behavior(name: str) -> BehaviorConfig:
    """The built-in behaviour of that name."""
    if name not in BEHAVIORS:
        raise ValueError(f"unknown behavior {name!r}; choose one of {', '.join(BEHAVIORS)}")
    return BEHAVIORS[name]
