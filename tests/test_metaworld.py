"""The Sawyer arm (robot=sawyer): Meta-World v3 tasks behind selfexp's EnvBase interface."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from selfexp.envs import make_env
from selfexp.envs.metaworld import MetaWorldEnv, task_benchmark, task_world, world_seed
from selfexp.robots import METAWORLD_TASKS, SAWYER_ARM_JOINTS


@pytest.mark.parametrize("behavior", list(METAWORLD_TASKS))
def test_every_task_builds_steps_and_passes_spec_check(behavior):
    env = make_env("sawyer", behavior, num_envs=2, seed=0, max_episode_steps=5)
    check_env_specs(env)
    td = env.rollout(12, break_when_any_done=False)
    assert td["next", "observation"].shape == (2, 12, 39)
    assert td["next", "observation"].dtype == torch.float32
    assert td["joint_pos"].shape == (2, 12, len(SAWYER_ARM_JOINTS))
    rewards = td["next", "reward"]
    assert torch.isfinite(rewards).all() and (rewards >= 0).all() and (rewards <= 10).all()
    # 5-step episodes: truncated (never terminated) on every 5th step, then reset
    truncated = td["next", "truncated"].squeeze(-1)[0]
    assert truncated.nonzero().flatten().tolist() == [4, 9]
    assert not td["next", "terminated"].any()
    assert td["next", "success"].dtype == torch.bool
    env.close()


def test_rewards_observations_and_success_are_meta_worlds_own():
    """World 0 of our env and a Meta-World env built and seeded by hand agree on every step, reset included."""
    task = METAWORLD_TASKS["window_close"]
    ours = MetaWorldEnv(task, num_envs=2, seed=7, max_episode_steps=10)
    ref = task_world(task_benchmark(task, 0), task, world_seed(7, 0))
    rng = np.random.default_rng(0)
    td = ours.reset()
    obs, _ = ref.reset()
    for t in range(25):
        np.testing.assert_allclose(td["observation"][0].numpy(), obs.astype(np.float32), rtol=0, atol=0)
        a = rng.uniform(-1, 1, size=(2, 4)).astype(np.float32)
        td["action"] = torch.from_numpy(a)
        td, nxt = ours.step_and_maybe_reset(td)
        obs, r, _, _, info = ref.step(a[0])
        assert float(td["next", "reward"][0]) == pytest.approx(r, rel=1e-6)
        assert bool(td["next", "success"][0]) == bool(info["success"])
        np.testing.assert_allclose(td["next", "joint_pos"][0].numpy(), ref.data.qpos[:7], atol=1e-6)
        if (t + 1) % 10 == 0:
            obs, _ = ref.reset()
        td = nxt
    ours.close()


def test_seeded_resets_reproduce_and_place_objects_anew():
    env = make_env("sawyer", "faucet_close", num_envs=3, seed=3)

    def placements():
        env.set_seed(11)
        first = env.reset()["observation"][:, 4:7].clone()  # the faucet's position
        second = env.reset()["observation"][:, 4:7].clone()
        return first, second

    a1, a2 = placements()
    b1, b2 = placements()
    assert torch.equal(a1, b1) and torch.equal(a2, b2)  # the same seed, the same placements
    assert not torch.equal(a1, a2)  # a new placement at every reset (Continual World's random_init_all)
    assert len({tuple(x.tolist()) for x in a1}) == 3  # and each world its own
    env.set_seed(12)
    assert not torch.equal(env.reset()["observation"][:, 4:7], a1)
    env.close()


def test_the_global_numpy_generator_is_left_alone():
    np.random.seed(0)
    before = np.random.get_state()[1].copy()
    env = make_env("sawyer", "hammer", num_envs=2, seed=0)
    env.rollout(3)
    env.reset()
    assert np.array_equal(np.random.get_state()[1], before)
    env.close()


def test_behaviours_and_robots_must_match_and_bad_options_are_refused():
    with pytest.raises(ValueError, match="not for robot 'sawyer'"):
        make_env("sawyer", "walk")
    with pytest.raises(ValueError, match="not for robot 'quadruped'"):
        make_env("quadruped", "hammer")
    with pytest.raises(ValueError, match="terminate_on_fall=True"):
        make_env("sawyer", "hammer", terminate_on_fall=True)
    with pytest.raises(ValueError, match="max_episode_steps=501"):
        make_env("sawyer", "hammer", max_episode_steps=501)
