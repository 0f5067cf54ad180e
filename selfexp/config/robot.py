"""The robot group (robot=...) and the curriculum group (curriculum=...): what a run trains, and in what order."""

from __future__ import annotations

from dataclasses import dataclass, field

from selfexp.config.checks import require_choice, require_range
from selfexp.robot_kinds import TRAINABLE_ROBOTS, check_backend
from selfexp.robots import CONES


@dataclass
class RobotConfig:
    """The robot and its environment settings."""

    name: str = "quadruped"
    # another MJCF file for this robot (same joints and actuators); empty = the bundled model
    xml_path: str | None = None
    # end episodes early when the torso falls (off: time limit only, as the paper)
    terminate_on_fall: bool = False
    # reset noise on joint angles (rad, uniform) and velocities (Gaussian std)
    reset_noise_scale: float = 0.1
    # friction cone: null = the model file's (pyramidal, the physics every run so far trained in); elliptic makes
    # MuJoCo C and the GPU engines agree (they pick other contact tangent frames; docs/cluster.md)
    cone: str | None = None
    # physics engine: mujoco (MuJoCo C on CPU threads) or mjx (MuJoCo XLA on jax's device for `device`, the GPU's
    # with device=cuda; needs the `gpu` extra, docs/gpu.md); robot=sawyer: mujoco (Meta-World's own envs, one
    # after the other) or batched (its task code batched in torch, physics on every allowed core; the same
    # results, docs/metaworld.md)
    backend: str = "mujoco"

    def __post_init__(self) -> None:
        require_choice("robot.name", self.name, TRAINABLE_ROBOTS)
        if self.cone is not None:
            require_choice("robot.cone", self.cone, tuple(CONES))
        check_backend("robot.backend", self.backend, self.name)
        require_range("robot.reset_noise_scale", self.reset_noise_scale, low=0)


@dataclass
class CurriculumConfig:
    """The behaviours of one cycle, in order; single-behaviour controls repeat one behaviour."""

    name: str = "walk_wiggle_bob"
    behaviors: list[str] = field(default_factory=lambda: ["walk", "wiggle", "bob"])

    def __post_init__(self) -> None:
        if not self.behaviors:
            raise ValueError(f"curriculum {self.name!r} has no behaviors")

    @property
    def is_control(self) -> bool:
        return len(set(self.behaviors)) == 1
