"""The training env of a run's config, built in one place (the experiment, the replay recorder and transfers),
and what a run reads of it before it trains (`probe_env`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from selfexp import interrupt, memory
from selfexp.config import TrainConfig
from selfexp.envs import RobotEnv, make_env
from selfexp.memory import Need, SizeTooBig
from selfexp.policy import NetworkSpec
from selfexp.robots import Robot
from selfexp.seeds import baseline_seed
from selfexp.training.sac import network_spec, replay_buffer_bytes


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


@dataclass(frozen=True)
class RunEnvInfo:
    """What a run needs of its robot's env before it trains: read once from a one-world probe env."""

    robot: Robot
    action_spec: Any  # of one world
    control_dt: float
    reports_success: bool
    world_bytes: int  # the physics' memory per world

    def network_spec(self, tc: TrainConfig) -> NetworkSpec:
        return network_spec(tc.network, self.robot.obs_dim, self.robot.action_dim)

    def robot_info(self, tc: TrainConfig) -> dict:
        """The manifest's robot block."""
        r = self.robot
        return {
            "name": r.name,
            "obs_dim": r.obs_dim,
            "action_dim": r.action_dim,
            "joint_names": list(r.joint_names),
            "joint_lower": r.joint_lower.tolist(),
            "joint_upper": r.joint_upper.tolist(),
            "observation_layout": r.obs_layout.records(),
            "control_dt": self.control_dt,
            "max_episode_steps": tc.profile.max_episode_steps,
        }


def probe_env(tc: TrainConfig, behavior: str) -> RunEnvInfo:
    """The robot, specs and sizes of the run's env for `behavior` (one world, closed at once); refuses
    plateau.pass_metric=success for a robot without task success, and sizes that cannot fit (SizeTooBig)."""
    probe = make_train_env(tc, behavior, num_envs=1, seed=0)
    info = RunEnvInfo(
        probe.robot,
        probe.action_spec,
        float(probe.control_dt),
        probe.reports_success,
        probe.bytes_per_world(),
    )
    probe.close()
    if tc.plateau.pass_metric == "success" and not info.reports_success:
        raise ValueError(
            f"plateau.pass_metric=success: robot {tc.robot.name!r} reports no task success; use return"
        )
    refuse_sizes_that_cannot_fit(tc, info)
    return info


def refuse_sizes_that_cannot_fit(tc: TrainConfig, info: RunEnvInfo) -> None:
    """SizeTooBig for a replay buffer or a number of worlds whose arrays cannot fit, before any file is written."""
    p, obs, act, device = tc.profile, info.robot.obs_dim, info.robot.action_dim, str(tc.device)
    batch = replay_buffer_bytes(p.num_envs * p.steps_per_batch, obs, act)  # a collector batch, and its copy
    worlds = f"profile.num_envs={p.num_envs}"
    too_big = memory.cannot_fit(
        [
            Need(
                f"profile.buffer_size={p.buffer_size}",
                "the replay buffer",
                replay_buffer_bytes(p.buffer_size, obs, act),
                device,
            ),
            Need(worlds, f"the physics of {p.num_envs} worlds", p.num_envs * info.world_bytes),
            Need(worlds, "their collector batches", 2 * batch, device),
        ]
    )
    if too_big:
        raise SizeTooBig(too_big)


def random_baselines(tc: TrainConfig, behaviors: list[str], manifest: dict) -> None:
    """A uniform random policy's mean episode return (and success share) per behaviour not yet in the manifest's
    random_returns, from a seed of the run's own."""
    for position, b in enumerate(dict.fromkeys(behaviors)):
        if b in manifest["random_returns"]:
            continue
        seed = baseline_seed(tc.seed, position, tc.seeding)
        env = make_train_env(tc, b, num_envs=min(16, tc.profile.num_envs), seed=seed)
        # the random actions come from torch's global generator: seed it here (and restore it after), so
        # the baseline depends on the run's seed only, not on what consumed random numbers before
        with torch.no_grad(), torch.random.fork_rng():
            torch.manual_seed(seed)
            td = env.rollout(tc.profile.max_episode_steps, break_when_any_done=False)
        manifest["random_returns"][b] = float(td["next", "reward"].sum(-2).mean())
        manifest.setdefault("random_return_seeds", {})[b] = seed
        if ("next", "episode_success") in td.keys(True):  # the share of its episodes with a success
            success = td["next", "episode_success"][..., -1, :].float().mean()
            manifest.setdefault("random_success", {})[b] = float(success)
        env.close()
        interrupt.check()
