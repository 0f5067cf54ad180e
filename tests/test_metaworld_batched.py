"""The arm's batched env (robot.backend=batched) against Meta-World's own envs: every step of recorded trajectories."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from selfexp.config.behavior import METAWORLD_TASKS
from selfexp.envs import BatchedMetaWorldEnv, MetaWorldEnv, make_env
from selfexp.envs.metaworld import INFO_TERMS, task_benchmark, task_world
from selfexp.envs.metaworld_tasks import TASKS
from selfexp.seeds import world_seed

STEPS = 230  # past the 200-step episode's end: the replay crosses a reset
TOL = 1e-6


def expert(task: str):
    """Meta-World's scripted policy of the task (SawyerHammerV3Policy for hammer-v3, ...)."""
    import metaworld.policies as policies

    name = "Sawyer" + "".join(p.capitalize() for p in task[: -len("-v3")].split("-")) + "V3Policy"
    return getattr(policies, name)()


def record(task: str, seed: int, n: int) -> dict[str, np.ndarray]:
    """Meta-World's own envs, seeded as the batched env seeds its worlds: world 0 follows the expert, world 1 the
    expert with noise, the others random actions; resets by Meta-World's reset() at the episode's end."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mt1 = task_benchmark(task, seed)
        worlds = [task_world(mt1, task, world_seed(seed, i)) for i in range(n)]
    rng = np.random.default_rng(1)
    policy = expert(task)
    obs = np.stack([w.reset()[0] for w in worlds])
    out = {"first_obs": obs.copy(), "actions": [], "obs": [], "reset_obs": [], "reward": [], "success": []}
    out.update({k: [] for k in INFO_TERMS})
    for t in range(STEPS):
        act = np.stack(
            [
                policy.get_action(obs[0]),
                policy.get_action(obs[1]) + rng.normal(0.0, 0.3, 4),
                *rng.uniform(-1, 1, (n - 2, 4)),
            ]
        )
        act = np.clip(act, -1.0, 1.0).astype(np.float32)
        out["actions"].append(act)
        rows = [w.step(a) for w, a in zip(worlds, act, strict=True)]
        out["obs"].append(np.stack([r[0] for r in rows]))
        out["reward"].append([r[1] for r in rows])
        out["success"].append([bool(r[4]["success"]) for r in rows])
        for k in INFO_TERMS:
            out[k].append([float(r[4][k]) for r in rows])
        obs = out["obs"][-1].copy()
        if (t + 1) % 200 == 0:
            obs = np.stack([w.reset()[0] for w in worlds])
            out["reset_obs"].append(obs.copy())
    for w in worlds:
        w.close()
    return {k: np.asarray(v) for k, v in out.items()}


@pytest.mark.parametrize("task", sorted(TASKS))
def test_every_step_equals_meta_worlds_own_envs(task):
    """Observations, rewards, success flags and info terms within 1e-6 of Meta-World's at every step, through the
    worker process (world 2 steps there on a 2-core machine) and across a reset."""
    n, seed = 3, 11
    ref = record(task, seed, n)
    env = BatchedMetaWorldEnv(task, num_envs=n, seed=seed, workers=1)
    try:
        td = env.reset()
        np.testing.assert_allclose(td["observation"].numpy(), ref["first_obs"].astype(np.float32), atol=TOL)
        successes = 0
        for t in range(STEPS):
            td.set("action", torch.from_numpy(ref["actions"][t]))
            td, nxt = env.step_and_maybe_reset(td)
            where = f"{task} step {t + 1}"
            np.testing.assert_allclose(env.last_obs64.numpy(), ref["obs"][t], atol=TOL, rtol=0, err_msg=where)
            terms = env.last_terms64
            np.testing.assert_allclose(
                terms["reward"].numpy(), ref["reward"][t], atol=TOL, rtol=0, err_msg=where
            )
            assert terms["success"].numpy().tolist() == ref["success"][t].tolist(), where
            assert td["next", "success"].squeeze(-1).tolist() == ref["success"][t].tolist(), where
            for k in INFO_TERMS:
                np.testing.assert_allclose(
                    terms[k].numpy(), ref[k][t], atol=TOL, rtol=0, err_msg=f"{where} {k}"
                )
            successes += int(ref["success"][t].sum())
            if (t + 1) % 200 == 0:
                assert td["next", "truncated"].all()
                np.testing.assert_allclose(nxt["observation"].numpy(), ref["reset_obs"][0].astype(np.float32),
                                           atol=TOL, err_msg=f"{task} reset")  # fmt: skip
            td = nxt
        # the expert's world reaches the task's success, so its branches of the reward are compared too
        assert successes > 0
    finally:
        env.close()


def test_specs_seeding_and_the_same_results_as_the_serial_env():
    """check_env_specs passes; the batched env gives the serial env's episodes; seeds reproduce and differ."""
    env = BatchedMetaWorldEnv("faucet-close-v3", num_envs=4, seed=3)
    serial = MetaWorldEnv("faucet-close-v3", num_envs=4, seed=3)
    try:
        torch.manual_seed(0)
        a = env.rollout(30, break_when_any_done=False)
        torch.manual_seed(0)
        b = serial.rollout(30, break_when_any_done=False)
        for key in ["observation", ("next", "reward"), ("next", "success"), "joint_pos"]:
            torch.testing.assert_close(a[key], b[key], atol=TOL, rtol=0)
        first = env.reset()["observation"].clone()
        env.set_seed(3)
        serial.set_seed(3)
        np.testing.assert_array_equal(
            env.reset()["observation"].numpy(), serial.reset()["observation"].numpy()
        )
        env.set_seed(4)
        assert not torch.equal(env.reset()["observation"], first)
        check_env_specs(env)
    finally:
        env.close()
        serial.close()


def test_backend_is_chosen_by_config_and_bad_choices_are_refused():
    env = make_env("sawyer", "hammer", num_envs=2, seed=0, backend="batched")
    try:
        assert isinstance(env, BatchedMetaWorldEnv) and env.physics_threads >= 1
    finally:
        env.close()
    with pytest.raises(ValueError, match=r"robot 'sawyer' takes one of mujoco, batched"):
        make_env("sawyer", "hammer", num_envs=2, seed=0, backend="mjx")
    with pytest.raises(ValueError, match=r"the legged robots take one of mujoco, mjx"):
        make_env("quadruped", "walk", num_envs=2, seed=0, backend="batched")
    assert set(METAWORLD_TASKS.values()) == set(TASKS)


def test_a_worker_that_dies_is_reported_in_one_line():
    env = BatchedMetaWorldEnv("window-close-v3", num_envs=2, seed=0, workers=1)
    try:
        td = env.reset()
        env._pool._procs[0].kill()
        env._pool._procs[0].join()
        td.set("action", torch.zeros(2, 4))
        with pytest.raises(RuntimeError, match=r"^the Meta-World worker of worlds 1-1 exited$"):
            env.step(td)
    finally:
        env.close()


def test_the_arms_paper_profile_uses_the_batched_env_and_the_demo_meta_worlds_own():
    import os

    from hydra import compose, initialize_config_dir

    from selfexp.config import register_configs, register_resolvers

    register_configs()
    register_resolvers()
    with initialize_config_dir(config_dir=os.path.abspath("conf"), version_base=None):
        assert compose("train", overrides=["robot=sawyer", "profile=paper"]).robot.backend == "batched"
        assert compose("train", overrides=["robot=sawyer"]).robot.backend == "mujoco"
        cfg = compose("train", overrides=["robot=sawyer", "profile=paper", "robot.backend=mujoco"])
        assert cfg.robot.backend == "mujoco"


@pytest.mark.slow
def test_sawyer_trains_on_the_batched_env_through_the_app(tmp_path):
    from selfexp import rundir
    from tests.conftest import run_app

    run = tmp_path / "run"
    run_app("launch/train.py", "robot=sawyer", "robot.backend=batched", "profile=smoke", "logger=none",
            "profile.cycles=1", "curriculum=hammer_only", "curriculum.behaviors=[hammer]", "plateau.min_steps=320", "plateau.max_steps=320",
            "plateau.pass_metric=success", "plateau.pass_success=0", f"hydra.run.dir={run}", cwd=tmp_path)  # fmt: skip
    m = rundir.read_manifest(run)
    assert m["status"] == "finished" and m["robot"]["name"] == "sawyer"
    assert [p["behavior"] for p in m["phases"]] == ["hammer"]
    (ck,) = rundir.checkpoints(run)
    assert ck.meta["env_steps"] == 320 and 0.0 <= ck.meta["success_rate"] <= 1.0
