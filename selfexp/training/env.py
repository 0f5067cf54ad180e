"""The training env of a run's config, built in one place (the runner, the replay recorder and transfers)."""

from __future__ import annotations

from typing import Any

from selfexp.config import TrainConfig
from selfexp.envs import RobotEnv, make_env


def env_options(tc: TrainConfig) -> dict[str, Any]:
    """make_env's options that a run's config fixes for every env of the run (what the policy was trained in)."""
    return {
        "max_episode_steps": tc.profile.max_episode_steps,
        "terminate_on_fall": tc.robot.terminate_on_fall,
        "reset_noise_scale": tc.robot.reset_noise_scale,
        "xml_path": tc.robot.xml_path,
        "cone": tc.robot.cone,
        "backend": tc.robot.backend,
    }


def make_train_env(
    tc: TrainConfig, behavior: str, *, num_envs: int, seed: int, keep_awake: bool = False
) -> RobotEnv:
    """The env of one behaviour of the run, with how this job runs it (device, compiled maths, awake cores)."""
    return make_env(
        tc.robot.name,
        tc.behaviors[behavior],
        num_envs=num_envs,
        seed=seed,
        **env_options(tc),
        compile=tc.profile.compile_env,
        device=tc.device,
        keep_cores_awake=keep_awake,
    )
