"""The batched environment: specs, rewards, determinism, resets and errors."""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from selfexp.envs import BEHAVIORS, RobotEnv, make_env
from selfexp.envs import rewards as R
from selfexp.envs import state as S
from selfexp.envs.batched import BatchedMujocoEnv
from selfexp.envs.contract import SUCCESS_KEYS
from selfexp.robot_kinds import robot_kind
from selfexp.robots import SAWYER_OBSERVATION, robot_model

OBS_DIM = {"quadruped": 36, "hexapod": 66}


@pytest.mark.parametrize("robot", ["quadruped", "hexapod"])
@pytest.mark.parametrize("behavior", list(BEHAVIORS))
def test_check_env_specs_for_every_robot_and_behavior(robot, behavior):
    env = make_env(robot, behavior, num_envs=3, seed=1, max_episode_steps=10)
    check_env_specs(env)
    td = env.reset()
    assert td["observation"].shape == (3, OBS_DIM[robot])
    assert td["observation"].dtype == torch.float32
    assert env.action_spec.shape == (3, robot_model(robot).num_joints)
    env.close()


# one small env of each class: (make_env's robot, behaviour, options)
CONTRACT_ENVS = {
    "BatchedMujocoEnv": ("quadruped", "walk", {}),
    "MetaWorldEnv": ("sawyer", "hammer", {}),
    "BatchedMetaWorldEnv": ("sawyer", "hammer", {"backend": "batched"}),
}


@pytest.mark.parametrize("name", list(CONTRACT_ENVS))
def test_every_env_class_meets_the_env_contract_and_reports_success_as_its_flag_says(name):
    robot, behavior, options = CONTRACT_ENVS[name]
    env = make_env(robot, behavior, num_envs=2, seed=0, max_episode_steps=4, **options)
    try:
        assert type(env).__name__ == name and isinstance(env, RobotEnv)
        assert env.reports_success == robot_kind(robot).reports_success == (robot == "sawyer")
        assert env.num_envs == 2 and env.control_dt > 0
        assert env.physics_threads >= 1 and env.bytes_per_world() >= 0
        env.limit_physics_threads(1)
        assert env.action_spec.shape == (2, env.robot.action_dim)
        assert env.observation_spec["observation"].shape == (2, env.robot.obs_dim)
        assert env.observation_spec["joint_pos"].shape == (2, env.robot.num_joints)
        check_env_specs(env)
        roll = env.rollout(5, break_when_any_done=False)
        for keys in (env.observation_spec.keys(), roll.keys(), roll["next"].keys()):
            assert all((k in keys) == env.reports_success for k in SUCCESS_KEYS)
        if env.reports_success:
            # an episode's success is any step's, and a new episode starts without one
            success, episode = (
                roll["next", "success"].squeeze(-1),
                roll["next", "episode_success"].squeeze(-1),
            )
            assert torch.equal(episode[:, :4], torch.cummax(success[:, :4].int(), dim=1).values.bool())
            assert not roll["episode_success"][:, 0].any()
    finally:
        env.close()


def _state(robot="quadruped", *, linvel=(0, 0, 0), angvel=(0, 0, 0), action=None, prev_action=None, n=1):
    """A BodyState of the home pose moving with the given torso velocities."""
    r = robot_model(robot)
    qpos = torch.tensor(r.home_qpos, dtype=torch.float32).repeat(n, 1)
    qvel = torch.zeros(n, r.model.nv)
    qvel[:, 0:3] = torch.tensor(linvel, dtype=torch.float32)
    qvel[:, 3:6] = torch.tensor(angvel, dtype=torch.float32)
    j = r.num_joints
    a = torch.zeros(n, j) if action is None else action
    pa = torch.zeros(n, j) if prev_action is None else prev_action
    dt = 1 / 120
    target = torch.tensor([1000.0, 0.0])
    # the previous potential is where the torso was one control step ago at this velocity
    prev_pos = qpos[:, 0:2] - qvel[:, 0:2] * (2 * dt)
    return S.body_state(
        qpos,
        qvel,
        joint_qpos_idx=torch.as_tensor(r.qpos_adr),
        joint_dof_idx=torch.as_tensor(r.dof_adr),
        joint_lower=torch.as_tensor(r.joint_lower, dtype=torch.float32),
        joint_upper=torch.as_tensor(r.joint_upper, dtype=torch.float32),
        action=a,
        prev_action=pa,
        prev_potential=S.potential(prev_pos, target, dt),
        yaw_streak_s=torch.zeros(n),
        target_xy=target,
        physics_dt=dt,
        fall_height=0.31,
    )


def _reward(s, behavior, **kw):
    cfg = R.behavior(behavior)
    if kw:
        import dataclasses

        cfg = dataclasses.replace(cfg, **kw)
    return float(sum(R.reward_terms(s, cfg).values()))


@pytest.mark.parametrize("robot", ["quadruped", "hexapod"])
def test_forward_velocity_raises_walk(robot):
    still = _reward(_state(robot), "walk")
    forward = _reward(_state(robot, linvel=(1.0, 0, 0)), "walk")
    backward = _reward(_state(robot, linvel=(-1.0, 0, 0)), "walk")
    assert backward < still < forward
    # the progress term is 2 x forward speed (potential over the 1/120 s physics step, 60 Hz control)
    terms = R.reward_terms(_state(robot, linvel=(1.0, 0, 0)), R.behavior("walk"))
    assert float(terms["progress"]) == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize("direction", [1, -1])
def test_yaw_in_the_chosen_direction_raises_wiggle_and_the_opposite_lowers_it(direction):
    still = _reward(_state(), "wiggle", direction=direction)
    chosen = _reward(_state(angvel=(0, 0, 1.5 * direction)), "wiggle", direction=direction)
    opposite = _reward(_state(angvel=(0, 0, -1.5 * direction)), "wiggle", direction=direction)
    assert opposite < still < chosen
    # drifting sideways costs
    assert _reward(_state(linvel=(0, 0.5, 0)), "wiggle") < still


def test_upward_velocity_raises_bob():
    still = _reward(_state(), "bob")
    assert _reward(_state(linvel=(0, 0, 0.5)), "bob") > still
    assert _reward(_state(linvel=(0, 0, -0.5)), "bob") == pytest.approx(still)
    assert _reward(_state(linvel=(0.5, 0, 0)), "bob") < still


@pytest.mark.parametrize("behavior", list(BEHAVIORS))
def test_a_jerky_action_lowers_every_behavior(behavior):
    j = robot_model("quadruped").num_joints
    smooth = torch.full((1, j), 0.3)
    jerky_prev = -smooth
    steady = _reward(_state(action=smooth, prev_action=smooth), behavior)
    jerky = _reward(_state(action=smooth, prev_action=jerky_prev), behavior)
    if behavior == "walk":
        # walk has no jerk term; IsaacLab's Ant penalises torque and energy instead
        assert _reward(_state(action=smooth), behavior) < _reward(_state(), behavior)
    else:
        assert jerky < steady


def test_streak_counts_clean_wiggle_and_resets_on_backward_yaw():
    p = R.behavior("wiggle").params
    streak = torch.zeros(3, dtype=torch.int64)
    w = torch.tensor([[0, 0, 0.5], [0, 0, 0.05], [0, 0, -0.5]])
    streak = R.update_streak(streak + 4, w, p)
    assert streak.tolist() == [5, 4, 0]


def test_env_step_reports_each_term_and_they_sum_to_the_reward():
    env = make_env("quadruped", "wiggle", num_envs=4, seed=0)
    td = env.reset()
    td["action"] = env.action_spec.rand()
    out = env.step(td)["next"]
    terms = out["reward_terms"]
    assert set(terms.keys()) == set(R.behavior("wiggle").weights)
    total = sum(terms[k] for k in terms.keys())
    torch.testing.assert_close(total, out["reward"])


def test_scripted_motion_in_physics_moves_rewards_the_right_way():
    """A torso pushed forward earns more walk reward than one at rest, in the real physics."""
    env = make_env("quadruped", "walk", num_envs=2, seed=0, reset_noise_scale=0.0)
    td = env.reset()
    qvel = env._qvel_slice
    env._state[0, qvel.start] = 1.5  # world x velocity of world 0
    td["action"] = torch.zeros(2, 8)
    r = env.step(td)["next", "reward"].squeeze(-1)
    assert r[0] > r[1]


def _run(seed, steps=30, n=8):
    env = make_env("quadruped", "walk", num_envs=n, seed=seed, max_episode_steps=12)
    torch.manual_seed(123)
    actions = torch.rand(steps, n, 8) * 2 - 1
    td = env.reset()
    obs = []
    for t in range(steps):
        td["action"] = actions[t]
        td, td = env.step_and_maybe_reset(td)
        obs.append(td["observation"].clone())
    env.close()
    return torch.stack(obs)


def test_identical_seeds_give_identical_results_and_different_seeds_differ():
    a, b, c = _run(3), _run(3), _run(4)
    torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert not torch.equal(a, c)


def _assert_same_motion(envs, steps: int) -> None:
    """The envs (then closed) move alike under the same actions: a fixed function of the observation."""

    def policy(td):
        return td.set("action", torch.sin(3 * td["observation"][..., :8]))

    rolls = [env.rollout(steps, policy, break_when_any_done=False) for env in envs]
    for env in envs:
        env.close()
    for roll in rolls[1:]:
        torch.testing.assert_close(
            rolls[0]["next", "observation"], roll["next", "observation"], rtol=0, atol=0
        )


def test_physics_threads_follow_torch_threads_and_do_not_change_results():
    """nthread=0 steps the worlds on at most torch's intra-op thread count (what OMP_NUM_THREADS, a launcher
    or profile.threads set), and how many threads step them never changes what they do."""
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = make_env("quadruped", "walk", num_envs=4, seed=0, min_physics_ms_per_thread=0)
        assert one.physics_threads == 1
    finally:
        torch.set_num_threads(before)
    two = make_env("quadruped", "walk", num_envs=4, seed=0, nthread=2)
    assert two.physics_threads == 2
    _assert_same_motion([one, two], 20)


def test_a_shared_machine_cuts_the_physics_threads_of_an_open_env_without_changing_results():
    """limit_physics_threads (the training loop's answer to another job taking a core) moves every world in
    one chunk, as one thread would, and the worlds move exactly as before."""
    two = make_env("quadruped", "walk", num_envs=4, seed=0, nthread=2)
    cut = make_env("quadruped", "walk", num_envs=4, seed=0, nthread=2)
    cut.limit_physics_threads(1)
    assert cut._chunk == 4 and two._chunk == 2
    _assert_same_motion([two, cut], 20)


def test_automatic_physics_threads_use_the_cores_only_where_there_is_physics_enough():
    """nthread=0 caps torch's thread count at what the batch's physics pays for: a thread needs
    min_physics_ms_per_thread of single-threaded physics per control step (0: always all threads)."""
    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        every = make_env("quadruped", "walk", num_envs=8, seed=0, min_physics_ms_per_thread=0)
        never = make_env("quadruped", "walk", num_envs=8, seed=0, min_physics_ms_per_thread=1e9)
    finally:
        torch.set_num_threads(before)
    assert (every.physics_threads, never.physics_threads) == (2, 1)
    # the timing leaves the env as it was: it moves as an env that timed nothing
    state = never._state.copy()
    ms = never.single_thread_physics_ms()
    assert 0 < ms < 1e3 and np.array_equal(state, never._state)
    _assert_same_motion([every, never], 5)
    with pytest.raises(ValueError, match="min_physics_ms_per_thread must be >= 0"):
        make_env("quadruped", "walk", min_physics_ms_per_thread=-1)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="keep_cores_awake is Linux only")
def test_keep_cores_awake_spins_one_idle_priority_thread_per_cpu_while_an_env_is_open(monkeypatch):
    """keep_cores_awake: one SCHED_IDLE thread pinned to each CPU of the process while any such env is open,
    gone when the last closes (also when building one fails); a lower automatic thread threshold; same motion."""
    from selfexp.envs import awake

    cpus = sorted(os.sched_getaffinity(0))
    a = make_env("quadruped", "walk", num_envs=4, seed=0, keep_cores_awake=True)
    b = make_env("quadruped", "walk", num_envs=4, seed=0, keep_cores_awake=True, nthread=2)
    spinners = awake.spinner_threads()
    assert awake.holders() == 2 and len(spinners) == len(cpus)
    for cpu, t in zip(cpus, spinners, strict=True):
        assert os.sched_getscheduler(t.native_id) == os.SCHED_IDLE
        assert os.sched_getaffinity(t.native_id) == {cpu}
    assert a.cfg.min_physics_ms_per_thread == 0.2
    assert make_env("quadruped", "walk").cfg.min_physics_ms_per_thread == 0.75
    plain = make_env("quadruped", "walk", num_envs=4, seed=0)
    a.close()
    assert awake.holders() == 1 and len(awake.spinner_threads()) == len(cpus)
    _assert_same_motion([plain, b], 10)  # closes b, the last holder
    assert awake.holders() == 0 and awake.spinner_threads() == []
    assert not any(t.is_alive() for t in spinners)
    # an env that fails half-built lets go of the cores too
    monkeypatch.setattr(BatchedMujocoEnv, "_make_specs", lambda self: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        make_env("quadruped", "walk", keep_cores_awake=True)
    assert awake.holders() == 0 and awake.spinner_threads() == []


def test_finished_worlds_reset_automatically_and_report_truncation_not_termination():
    env = make_env("quadruped", "bob", num_envs=3, seed=0, max_episode_steps=5)
    roll = env.rollout(12, break_when_any_done=False)
    steps = roll["next", "step_count"].squeeze(-1)
    assert steps[:, :7].tolist()[0] == [1, 2, 3, 4, 5, 1, 2]
    assert roll["next", "truncated"].squeeze(-1)[:, 4].all()
    assert not roll["next", "terminated"].any()
    assert (roll["next", "done"] == roll["next", "truncated"]).all()
    # after the reset the torso is back near its start
    assert roll["observation"][:, 5, 0].sub(robot_model("quadruped").home_qpos[2]).abs().max() < 0.05


def test_fall_termination_is_an_option():
    """With terminate_on_fall a torso below the fall height ends the episode as `terminated`."""
    for flag in (True, False):
        env = make_env("quadruped", "walk", num_envs=2, seed=0, terminate_on_fall=flag)
        env.reset()
        state = torch.from_numpy(env._state).float()
        state[0, 1 + 2] = 0.2  # world 0's torso below the quadruped's 0.31 m fall height
        a = torch.zeros(2, 8)
        *_, reward, _count, done, terminated, truncated = env._compute(
            state, a, a.clone(), env._potential.clone(), env._streak.clone(), env._steps.clone()
        )
        assert terminated.squeeze(-1).tolist() == ([True, False] if flag else [False, False])
        assert not truncated.any() and torch.equal(done, terminated)
        if flag:
            assert reward[0, 0] == -2.0 and reward[1, 0] != -2.0


def test_observation_layout_matches_the_authors_ant():
    env = make_env("quadruped", "walk", num_envs=1, seed=0, reset_noise_scale=0.0)
    obs = env.reset()["observation"][0]
    r = robot_model("quadruped")
    assert obs[0] == pytest.approx(r.home_qpos[2], abs=1e-6)  # torso z
    assert obs[10] == pytest.approx(1.0, abs=1e-6)  # up projection of an upright torso
    assert obs[11] == pytest.approx(1.0, abs=1e-6)  # heading straight at the +x target
    q = torch.tensor(r.home_qpos[r.qpos_adr], dtype=torch.float32)
    lo, hi = torch.tensor(r.joint_lower), torch.tensor(r.joint_upper)
    torch.testing.assert_close(obs[12:20], ((2 * q - hi - lo) / (hi - lo)).float())
    assert torch.count_nonzero(obs[28:36]) == 0  # no previous action after a reset


@pytest.mark.parametrize("robot", ["quadruped", "hexapod", "sawyer"])
def test_observation_layout_tiles_the_observation_once(robot):
    """Every observation number belongs to exactly one named part, and the manifest's records say the same."""
    layout = SAWYER_OBSERVATION if robot == "sawyer" else robot_model(robot).obs_layout
    covered = np.zeros(layout.dim, dtype=int)
    for part in layout.slices.values():
        assert part.stop > part.start
        covered[part] += 1
    assert (covered == 1).all() and len(layout.slices) == len(layout.parts)
    assert [(r["name"], r["stop"] - r["start"]) for r in layout.records()] == list(layout.parts)
    if robot != "sawyer":
        assert layout.dim == OBS_DIM[robot] == robot_model(robot).obs_dim


def _named_parts(env: BatchedMujocoEnv, action: np.ndarray) -> dict[str, np.ndarray]:
    """Each observation part of every world, from MuJoCo's own kinematics of the env's physics state (float64)."""
    import mujoco

    m, r = env.robot.model, env.robot
    d = mujoco.MjData(m)
    torso = m.body(r.constants.TORSO_BODY).id
    rows = []
    for state, a in zip(env._state, action, strict=True):
        mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(m, d)
        rot = d.xmat[torso].reshape(3, 3).copy()
        vel = np.zeros(6)  # (angular, linear) in the torso frame
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, torso, vel, 1)
        yaw = np.arctan2(rot[1, 0], rot[0, 0])
        to_target = np.array([env.cfg.target_distance, 0.0]) - d.xpos[torso, :2]
        q = np.array([d.joint(n).qpos[0] for n in r.joint_names])
        lo, hi = np.array([m.joint(n).range for n in r.joint_names]).T
        rows.append(
            {
                "torso_z": d.xpos[torso, 2:3].copy(),
                "torso_linvel_body": vel[3:],
                "torso_angvel_body": vel[:3],
                "yaw": [yaw],
                "roll": [np.arctan2(rot[2, 1], rot[2, 2])],
                "angle_to_target": [np.angle(np.exp(1j * (np.arctan2(to_target[1], to_target[0]) - yaw)))],
                "up_proj": [rot[2, 2]],
                "heading_proj": [rot[:2, 0] @ to_target / np.linalg.norm(to_target)],
                "joint_pos_normalised": (2 * q - hi - lo) / (hi - lo),
                "joint_vel_scaled": S.DOF_VEL_SCALE * np.array([d.joint(n).qvel[0] for n in r.joint_names]),
                "previous_action": np.clip(a, -1.0, 1.0),
            }
        )
    return {k: np.stack([np.asarray(row[k], dtype=np.float64) for row in rows]) for k in rows[0]}


@pytest.mark.parametrize("robot", ["quadruped", "hexapod"])
def test_each_observation_part_is_the_physics_it_names(robot):
    """After a few random steps (a tilted, moving torso), each named slice of the observation equals the
    quantity MuJoCo computes for it from the env's physics state, and `joint_pos` is the joint angles."""
    env = make_env(robot, "walk", num_envs=3, seed=4)
    td = env.reset()
    g = np.random.default_rng(0)
    for _ in range(6):
        action = g.uniform(-1.2, 1.2, size=(3, env.robot.action_dim))
        td["action"] = torch.as_tensor(action, dtype=torch.float32)
        td = env.step(td)["next"]
    layout = env.robot.obs_layout
    obs = td["observation"].double().numpy()
    parts = _named_parts(env, action.astype(np.float32))
    assert list(parts) == list(layout.names)
    assert np.abs(parts["torso_linvel_body"]).max() > 1e-2 and abs(parts["roll"]).max() > 1e-3  # it moves
    for name, expected in parts.items():
        np.testing.assert_allclose(obs[:, layout[name]], expected, rtol=1e-4, atol=1e-5, err_msg=name)
    np.testing.assert_allclose(
        td["joint_pos"].double().numpy(),
        np.stack([[env._state[i][1 + a] for a in env.robot.qpos_adr] for i in range(3)]),
        rtol=1e-6,
    )
    env.close()


def test_bad_inputs_give_one_line_errors_naming_the_problem():
    with pytest.raises(ValueError, match=r"unknown robot 'hexapd'; choose one of quadruped, hexapod"):
        make_env("hexapd", "walk")
    with pytest.raises(ValueError, match=r"unknown behavior 'jump'; choose one of walk, wiggle, bob"):
        make_env("quadruped", "jump")
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['num_env'\]"):
        make_env("quadruped", "walk", num_env=4)
    env = make_env("quadruped", "walk", num_envs=2)
    td = env.reset()
    td["action"] = torch.zeros(2, 7)
    with pytest.raises(ValueError, match=r"action has shape \(2, 7\).*\(2, 8\)"):
        env.step(td)
    td["action"] = torch.zeros(2, 8)
    td["action"][1, 3] = float("nan")
    with pytest.raises(ValueError, match=r"NaN or inf in world\(s\) \[1\]"):
        env.step(td)


def test_compiled_observations_and_rewards_match_eager():
    """The compiled step gives the eager step's outputs and carried state, through automatic resets too."""
    pytest.importorskip("torch._inductor")
    kw = dict(num_envs=4, seed=5, max_episode_steps=20)
    eager, comp = make_env("quadruped", "wiggle", **kw), make_env("quadruped", "wiggle", compile=True, **kw)
    g = torch.Generator().manual_seed(0)
    t1, t2 = eager.reset(), comp.reset()
    for i in range(45):
        a = torch.rand(4, 8, generator=g) * 2 - 1
        t1["action"], t2["action"] = a, a.clone()
        o1, t1 = eager.step_and_maybe_reset(t1)
        o2, t2 = comp.step_and_maybe_reset(t2)
        o1, o2 = o1["next"], o2["next"]
        for key in (
            "observation",
            "reward",
            "joint_pos",
            *(("reward_terms", k) for k in o1["reward_terms"].keys()),
        ):
            torch.testing.assert_close(o1[key], o2[key], rtol=1e-5, atol=1e-5, msg=f"{key} at step {i}")
        for key in ("step_count", "done", "terminated", "truncated"):
            assert torch.equal(o1[key], o2[key]), f"{key} at step {i}"
        torch.testing.assert_close(t1["observation"], t2["observation"], rtol=1e-5, atol=1e-5)
    # the carried state that the compiled kernel updates in place
    for name in ("_action", "_prev_action", "_potential", "_streak", "_steps"):
        torch.testing.assert_close(getattr(eager, name), getattr(comp, name), rtol=1e-5, atol=1e-4, msg=name)
    assert eager._steps.max() < 20 and eager._steps.min() > 0  # two resets happened


def test_physics_state_is_float64_and_observations_float32():
    env = make_env("hexapod", "walk", num_envs=2)
    assert env._state.dtype == np.float64
    assert env.reset()["observation"].dtype == torch.float32
