"""The env contract: what the runner, the phase trainer, the replay recorder and the benchmarks need of a robot's
batched env, whichever of the three it is (selfexp.envs.batched's MuJoCo env, selfexp.envs.metaworld's and
selfexp.envs.metaworld_batched's Meta-World envs), and the specs and action checks they share.

Every env is a TorchRL `EnvBase` of batch size [num_envs] whose observation holds `observation`, `joint_pos`,
`step_count` and the weighted `reward_terms`, and, where it reports task success, `success` and
`episode_success`; actions are (num_envs, action_dim) in [-1, 1].
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol, runtime_checkable

import numpy as np
import torch
from torchrl.data import Bounded, Categorical, Composite, TensorSpec, Unbounded
from torchrl.envs import EnvBase

from selfexp.robots import Robot

# the observation keys of an env that reports task success (RobotEnv.reports_success): Meta-World's info["success"]
# of the step, and whether any step of the episode so far succeeded (an episode's success as Meta-World's
# evaluation counts it, which ends episodes at their first success)
SUCCESS_KEYS = ("success", "episode_success")


@runtime_checkable
class RobotEnv(Protocol):
    """What callers need of an env; callers branch on `reports_success` and the robot's kind, not on names.

    A Protocol rather than a base class: the envs already derive from TorchRL's EnvBase (and the batched Meta-World
    env from MetaWorldEnv) and share no implementation beyond the helpers below, so a second base would only add
    itself to their MRO (and its ABC metaclass would have to be merged with EnvBase's); the contract is checked
    structurally, and tests/test_envs.py checks each env against it."""

    num_envs: int
    # seconds of simulated time per control step
    control_dt: float
    # whether the observation carries SUCCESS_KEYS
    reports_success: bool
    robot: Robot
    observation_spec: Composite
    action_spec: TensorSpec
    reward_spec: TensorSpec
    done_spec: Composite

    @property
    def physics_threads(self) -> int:
        """How many threads (or processes) step the worlds."""
        ...

    def limit_physics_threads(self, k: int) -> None:
        """Step the worlds on at most `k` threads from now on, where the env can; results never change."""
        ...

    def bytes_per_world(self) -> int:
        """Host memory the env allocates per world for its physics, for the size check at start-up (0: none it
        sizes itself)."""
        ...


def make_specs(env: EnvBase, robot: Robot, terms: Iterable[str], *, reports_success: bool) -> None:
    """Set the observation, action, reward and done specs of `env` (num_envs worlds, float32 on env.device) for
    `robot`, with the named reward terms."""
    n, dev, f32 = env.num_envs, env.device, torch.float32
    flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool, device=dev)  # noqa: E731
    fields = {
        "observation": Unbounded(shape=(n, robot.obs_dim), dtype=f32, device=dev),
        "joint_pos": Unbounded(shape=(n, robot.num_joints), dtype=f32, device=dev),
        "step_count": Unbounded(shape=(n, 1), dtype=torch.int64, device=dev),
        **({k: flag() for k in SUCCESS_KEYS} if reports_success else {}),
        "reward_terms": Composite(
            {k: Unbounded(shape=(n, 1), dtype=f32, device=dev) for k in terms}, shape=(n,), device=dev
        ),
    }
    env.observation_spec = Composite(fields, shape=(n,), device=dev)
    env.action_spec = Bounded(low=-1.0, high=1.0, shape=(n, robot.action_dim), dtype=f32, device=dev)
    env.reward_spec = Unbounded(shape=(n, 1), dtype=f32, device=dev)
    env.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,), device=dev)


def check_action_shape(action: torch.Tensor, num_envs: int, robot: Robot) -> None:
    """A one-line error unless the action batch is (num_envs, robot.action_dim)."""
    expected = (num_envs, robot.action_dim)
    if tuple(action.shape) != expected:
        raise ValueError(
            f"action has shape {tuple(action.shape)}, but robot {robot.name!r} with num_envs={num_envs} takes "
            f"actions of shape {expected}"
        )


def finite_action_numpy(action: torch.Tensor) -> np.ndarray:
    """The action batch as float32 numpy on the CPU (a view where it is there), refused if not finite."""
    # numpy on a zero-copy view: a few microseconds, where the same checks as torch ops cost ~0.1 ms a step
    a = action.detach().to(device="cpu", dtype=torch.float32).numpy()
    if not np.isfinite(a).all():
        raise nonfinite_action(np.flatnonzero(~np.isfinite(a).all(-1)).tolist())
    return a


def nonfinite_action(rows: list[int]) -> ValueError:
    """The one-line error of an action batch with NaN or inf in the worlds `rows`."""
    return ValueError(f"action contains NaN or inf in world(s) {rows[:10]}{'...' if len(rows) > 10 else ''}")
