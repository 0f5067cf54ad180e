"""The MJX physics backend (env backend=mjx, the `gpu` extra) against MuJoCo C, on jax's CPU device.

Skipped where jax and mujoco-mjx are not installed (the default install; CI installs them, jax on CPU); the choice
and the missing-package errors are checked everywhere; the GPU test needs CUDA in torch and jax (the device check,
benchmarks/gpu_check.py). Tolerances sit above what was measured here (docs/gpu.md): MJX in float32 with elliptic
cones follows MuJoCo C to ~1e-4 per control step (rarely 1e-2); in float64 to float32 rounding; pyramidal
cones differ by ~0.04 a step (up to 1), since MJX picks other tangent frames for capsule-plane contacts.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest
import torch

import selfexp
from selfexp.envs import make_env
from selfexp.envs.env_config import EnvConfig

HAVE_MJX = all(importlib.util.find_spec(m) is not None for m in ("jax", "mujoco.mjx"))
needs_mjx = pytest.mark.skipif(
    not HAVE_MJX, reason='jax and mujoco-mjx not installed (pip install -e ".[gpu]")'
)
# one ulp of the walk potential (-distance / physics dt, ~1.2e5 at the 1000 m target) in float32: the walk reward's
# progress term moves by it when the two engines' torso positions round to neighbouring floats
POTENTIAL_ULP = float(np.spacing(np.float32(1000.0 * 120)))
CARRIED = ("_action", "_prev_action", "_potential", "_streak", "_steps")


def _pair(robot: str, cone: str | None, n: int = 8, **kw):
    opts = dict(num_envs=n, seed=3, cone=cone, **kw)
    return make_env(robot, "walk", backend="mujoco", **opts), make_env(robot, "walk", backend="mjx", **opts)


def _actions(n: int, nu: int, steps: int) -> torch.Tensor:
    return torch.rand(steps, n, nu, generator=torch.Generator().manual_seed(0)) * 2 - 1


def _step(env, td, action):
    td = td.clone()
    td["action"] = action
    return env.step(td)["next"]


def test_backend_choices_and_a_missing_package_are_one_line(monkeypatch):
    with pytest.raises(ValueError, match=r"^backend='warp': the legged robots take one of mujoco, mjx$"):
        EnvConfig(backend="warp")
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    with pytest.raises(ValueError, match=r"pip install -e \"\.\[gpu\]\"") as err:
        EnvConfig(backend="mjx")
    assert "\n" not in str(err.value)
    from selfexp.config import RobotConfig

    with pytest.raises(ValueError, match=r"^robot\.backend=mjx needs jax and mujoco\.mjx"):
        RobotConfig(backend="mjx")


def test_the_arm_refuses_another_backend():
    with pytest.raises(ValueError, match=r"^backend='mjx': robot 'sawyer' takes one of mujoco, batched$"):
        make_env("sawyer", "hammer", backend="mjx")


@needs_mjx
def test_mjx_env_passes_torchrl_spec_checks():
    from torchrl.envs.utils import check_env_specs

    from selfexp.envs import MjxBatchedEnv

    env = make_env("quadruped", "wiggle", num_envs=3, seed=1, max_episode_steps=5, backend="mjx")
    assert isinstance(env, MjxBatchedEnv)
    check_env_specs(env)
    td = env.reset()
    assert td["observation"].shape == (3, 36) and td["observation"].dtype == torch.float32
    # resets go through TorchRL's partial-reset path: the first world alone starts again
    td["action"] = torch.zeros(3, 8)
    _, td = env.step_and_maybe_reset(td)
    before = env._state_tensor().clone()
    td["_reset"] = torch.tensor([[True], [False], [False]])
    env.reset(td)
    after = env._state_tensor()
    assert torch.equal(after[1:], before[1:]) and not torch.equal(after[0], before[0])
    with pytest.raises(ValueError, match=r"NaN or inf in world\(s\) \[2\]"):
        env.step(env.reset().set("action", torch.tensor([[0.0] * 8, [0.0] * 8, [float("nan")] * 8])))
    env.close()


@needs_mjx
@pytest.mark.parametrize(
    "robot,cone,x64,max_tol,median_tol",
    [
        # measured over 100 steps (docs/gpu.md): max 2.3e-3 and 1.1e-2, medians 9e-5 and 4e-4
        ("quadruped", "elliptic", False, 1e-2, 1e-3),
        ("hexapod", "elliptic", False, 5e-2, 2e-3),
        # float64 MJX is MuJoCo C to the float32 rounding of the observation maths: max 7e-8 and 2.4e-7
        ("quadruped", "elliptic", True, 1e-6, 1e-7),
        ("hexapod", "elliptic", True, 1e-6, 1e-7),
        # the bundled robots' pyramidal cone: another engine's contact frames (max 0.22, median 0.04; hexapod 1.2)
        ("quadruped", None, False, 0.5, 0.1),
    ],
)
def test_same_states_and_actions_give_the_c_backends_observations_and_rewards(
    robot, cone, x64, max_tol, median_tol
):
    """One control step at a time from the C backend's own states (its trajectory under random actions, copied
    into the MJX env before each step with the per-world buffers the rewards carry)."""
    import jax

    with jax.enable_x64(x64):
        c, j = _pair(robot, cone)
        td_c = c.reset()
        # the same seed draws the same initial states on both backends
        torch.testing.assert_close(j.reset()["observation"], td_c["observation"], rtol=0, atol=1e-6)
        obs_err, rew_err = [], []
        for a in _actions(c.num_envs, c.action_spec.shape[-1], 40):
            j._write_states(np.arange(c.num_envs), c._state)
            for name in CARRIED:
                getattr(j, name).copy_(getattr(c, name))
            td_c, td_j = _step(c, td_c, a), _step(j, td_c, a)
            obs_err.append((td_j["observation"] - td_c["observation"]).abs().max().item())
            rew_err.append((td_j["reward"] - td_c["reward"]).abs().max().item())
        c.close()
        j.close()
    print(
        f"\n{robot} cone={cone} x64={x64}: one step, max |obs| {max(obs_err):.2e} (median {np.median(obs_err):.2e})"
    )
    assert max(obs_err) < max_tol and np.median(obs_err) < median_tol
    # rewards: the maths' error, and one float32 ulp of the walk potential where the positions round apart
    assert max(rew_err) < max_tol + 1.01 * POTENTIAL_ULP


@needs_mjx
def test_free_running_float64_mjx_with_elliptic_cones_follows_the_c_backend():
    """30 control steps from the same reset, each backend on its own states: with jax in float64 the engines agree
    to the float32 rounding of the observation maths; in float32 they drift apart slowly."""
    import jax

    steps = 30
    # measured: 6e-8 (float64) and 4e-4 (float32) after 30 steps; float32 worlds part after ~30 (0.25 at 100)
    for x64, obs_tol in ((True, 1e-6), (False, 1e-2)):
        with jax.enable_x64(x64):
            c, j = _pair("quadruped", "elliptic")
            td_c, td_j = c.reset(), j.reset()
            obs_err, rew_err = 0.0, 0.0
            for a in _actions(c.num_envs, c.action_spec.shape[-1], steps):
                td_c, td_j = _step(c, td_c, a), _step(j, td_j, a)
                obs_err = max(obs_err, (td_j["observation"] - td_c["observation"]).abs().max().item())
                rew_err = max(rew_err, (td_j["reward"] - td_c["reward"]).abs().max().item())
            print(
                f"\nfloat{64 if x64 else 32}: {steps} free steps, max |obs| {obs_err:.2e}, |reward| {rew_err:.2e}"
            )
            assert obs_err < obs_tol and rew_err < obs_tol + 1.01 * POTENTIAL_ULP
            c.close()
            j.close()


@needs_mjx
@pytest.mark.slow
def test_smoke_training_with_the_mjx_backend(tmp_path):
    from selfexp import rundir
    from tests.conftest import run_app

    run_dir = tmp_path / "run"
    proc = run_app(
        "launch/train.py",
        "profile=smoke",
        "robot.backend=mjx",
        "logger=none",
        f"runs_root={tmp_path}",
        f"hydra.run.dir={run_dir}",
        cwd=tmp_path,
    )
    assert "selfexp: finished" in proc.stdout and "libtpu" not in proc.stdout + proc.stderr
    assert rundir.read_train_config(run_dir)["robot"]["backend"] == "mjx"
    assert len(rundir.checkpoints(run_dir)) == 6
    # the jitted physics is in the machine's jax cache, so the next process on this machine skips XLA's compile
    cache = Path(os.environ.get("JAX_COMPILATION_CACHE_DIR", selfexp.JAX_CACHE_DIR))
    assert cache.is_dir() and any(cache.iterdir())


@needs_mjx
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_mjx_on_a_gpu_steps_the_actions_torch_just_made_as_jax_on_the_cpu_does():
    """MJX on the GPU (device=cuda) against MJX on jax's CPU, one control step at a time from the CPU env's
    states: the states stay on the GPU, and the actions are made by a torch kernel just before each step, so a
    DLPack hand-over that did not order torch's and jax's CUDA streams would step stale or unwritten actions
    (or read states jax is still writing) and miss by far more than float32 rounding."""
    import jax

    try:
        jax.devices("cuda")
    except RuntimeError:
        pytest.skip("jax has no CUDA backend in this process (its CUDA plugin; JAX_PLATFORMS=cuda,cpu)")
    n = 64
    opts = dict(num_envs=n, seed=3, cone="elliptic", backend="mjx")
    g, c = make_env("quadruped", "walk", device="cuda", **opts), make_env("quadruped", "walk", **opts)
    td_g, td_c = g.reset(), c.reset()
    assert td_g["observation"].device.type == "cuda" and g._state_tensor().device.type == "cuda"
    torch.testing.assert_close(td_g["observation"].cpu(), td_c["observation"], rtol=0, atol=1e-6)
    gen = torch.Generator(device="cuda").manual_seed(0)
    obs_err = []
    for _ in range(20):
        g._write_states(np.arange(n), c._state_tensor().double().numpy())
        for name in CARRIED:
            getattr(g, name).copy_(getattr(c, name))
        a = torch.rand(n, c.action_spec.shape[-1], device="cuda", generator=gen) * 2 - 1
        td_g, td_c = _step(g, td_c.to("cuda"), a), _step(c, td_c, a.cpu())
        obs_err.append((td_g["observation"].cpu() - td_c["observation"]).abs().max().item())
    g.close()
    c.close()
    print(f"\nMJX GPU vs CPU, one step: max |obs| {max(obs_err):.2e} (median {np.median(obs_err):.2e})")
    # the bounds of MJX against MuJoCo C (float32, elliptic); the same engine on two devices should do better
    assert max(obs_err) < 1e-2 and np.median(obs_err) < 1e-3
