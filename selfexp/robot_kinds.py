"""The trainable robots by kind: what each one's env is and can do, which callers branch on rather than on names."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass


@dataclass(frozen=True)
class RobotKind:
    """What a trainable robot's env is and can do: what callers branch on, rather than on the robot's name."""

    # its env's physics engines (robot.backend), the first the default
    backends: tuple[str, ...]
    # trains on Meta-World tasks (behaviours with a metaworld_task, selfexp.envs.metaworld), not on selfexp's reward
    # terms (selfexp.envs.batched)
    metaworld_tasks: bool
    # its env reports task success: `success` and `episode_success` beside the observation (the plateau's
    # pass_metric=success, Continual World's metrics)
    reports_success: bool
    # how a backend error names the robots of this kind
    who_takes: str


# the legged robots' env (selfexp.envs.batched): MuJoCo C, or MuJoCo XLA (selfexp.envs.mjx_backend)
LEGGED = RobotKind(backends=("mujoco", "mjx"), metaworld_tasks=False, reports_success=False,
                   who_takes="the legged robots take")  # fmt: skip
# the arm's envs: Meta-World's own, one after the other, or its task code batched in torch
# (selfexp.envs.metaworld_batched, the same results)
ARM = RobotKind(backends=("mujoco", "batched"), metaworld_tasks=True, reports_success=True,
                who_takes="robot 'sawyer' takes")  # fmt: skip
# robots the training environment can drive (quadruped_hw is a check model for tapes, not trained); `sawyer` is
# Meta-World's arm (selfexp.envs.metaworld), whose model comes with each task rather than from robot_assets
ROBOT_KINDS: dict[str, RobotKind] = {"quadruped": LEGGED, "hexapod": LEGGED, "sawyer": ARM}
TRAINABLE_ROBOTS = tuple(ROBOT_KINDS)


def robot_kind(robot: str) -> RobotKind:
    """The kind of a trainable robot, or a one-line error naming the trainable ones."""
    if robot not in ROBOT_KINDS:
        raise ValueError(f"unknown robot {robot!r}; choose one of {', '.join(TRAINABLE_ROBOTS)}")
    return ROBOT_KINDS[robot]


def check_backend(key: str, backend: str, robot: str | None = None) -> None:
    """A one-line error for a physics backend that `robot`'s env (None: the legged robots') does not have, or for
    `mjx` where jax and mujoco-mjx are not installed."""
    kind = LEGGED if robot is None else robot_kind(robot)
    if backend not in kind.backends:
        raise ValueError(f"{key}={backend!r}: {kind.who_takes} one of {', '.join(kind.backends)}")
    if backend == "mjx":
        missing = [m for m in ("jax", "mujoco.mjx") if importlib.util.find_spec(m) is None]
        if missing:
            raise ValueError(
                f"{key}=mjx needs {' and '.join(missing)}, which this environment lacks: "
                'pip install -e ".[gpu]" (jax and mujoco-mjx, docs/gpu.md)'
            )
