"""One TorchRL environment stepping N MuJoCo worlds of one robot with MuJoCo's own threaded C stepping.

Physics runs in `mujoco.rollout` on a persistent thread pool (the GIL is released while it runs);
observations and rewards are torch functions of the batched qpos/qvel (selfexp.envs.state / .rewards),
so nothing loops over worlds in Python. Finished worlds are reset through TorchRL's partial-reset path
(`step_and_maybe_reset`, used by collectors and `rollout(break_when_any_done=False)`). With
EnvConfig.backend="mjx" the physics runs on MuJoCo XLA instead (selfexp.envs.mjx_backend), the maths unchanged.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from selfexp.envs import awake, contract
from selfexp.envs import rewards as R
from selfexp.envs import state as S
from selfexp.envs.env_config import EnvConfig
from selfexp.robot_kinds import LEGGED
from selfexp.robots import RobotModel, compile_model, robot_model


class BatchedMujocoEnv(EnvBase):
    """N worlds of one robot and one behaviour, batch_size=[N], float32 tensors (a contract.RobotEnv)."""

    # the legged robots' behaviours have rewards, no task to succeed at (selfexp.robot_kinds.LEGGED)
    reports_success = LEGGED.reports_success

    def __init__(self, cfg: EnvConfig, behavior: R.BehaviorConfig, seed: int = 0):
        super().__init__(device=torch.device(cfg.device), batch_size=torch.Size([cfg.num_envs]))
        self.cfg = cfg
        self.behavior = behavior
        self.robot: RobotModel = (
            robot_model(cfg.robot, cfg.cone)
            if cfg.xml_path is None
            else compile_model(cfg.robot, cfg.xml_path, cfg.cone)
        )
        m = self.robot.model
        self._nq, self._nv, self._nu = m.nq, m.nv, m.nu
        self.num_envs = cfg.num_envs
        self.physics_dt = float(m.opt.timestep)
        self.control_dt = self.physics_dt * cfg.substeps
        self.fall_height = float(self.robot.constants.FALL_HEIGHT)
        self._params = behavior.params
        # the home pose's full physics state (time, qpos, qvel), float64: what resets start from
        self._template = np.zeros(self.robot.nstate)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key(self.robot.constants.HOME_KEYFRAME).id)
        mujoco.mj_getState(m, d, self._template, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self._holds_awake = False
        if cfg.keep_cores_awake:
            awake.acquire()  # before the thread choice below, so it is timed as the env will run
            self._holds_awake = True
        try:
            self._setup_physics_and_maths(seed)
        except BaseException:
            self._free_threads()  # a half-built env lets go of MuJoCo's pool and the spinners too
            raise

    def _setup_physics_and_maths(self, seed: int) -> None:
        self._setup_physics()
        self._setup_maths(seed)

    def bytes_per_world(self) -> int:
        """Host memory of one world's physics buffers (_setup_physics's arrays), for the size check at start-up."""
        nstate, substeps, nsens = self.robot.nstate, self.cfg.substeps, self.robot.model.nsensordata
        return 8 * (nstate * (1 + substeps) + substeps * (self._nu + nsens) + self._nv) + 4 * nstate

    def _setup_physics(self) -> None:
        """The physics state of every world and what steps it (a backend overrides this, `_physics_step`,
        `_stepped_state`, `_state_tensor` and `_write_states`)."""
        cfg, m, n = self.cfg, self.robot.model, self.num_envs
        # physics buffers (float64, what mujoco.rollout reads and writes)
        self._state = np.tile(self._template, (n, 1))
        # float32 copy of the state that the observation/reward maths reads (one numpy cast per step)
        self._state32 = np.zeros(self._state.shape, dtype=np.float32)
        self._state32_t = torch.from_numpy(self._state32)
        self._ctrl = np.zeros((n, cfg.substeps, self._nu))
        self._out = np.zeros((n, cfg.substeps, self.robot.nstate))
        self._out_sens = np.zeros((n, cfg.substeps, m.nsensordata))
        # solver warm start from zero at every control step, so results never depend on thread scheduling
        self._warmstart = np.zeros((n, self._nv))
        self._models = [m] * n
        self._nthread = self._choose_threads()
        self._datas = [mujoco.MjData(m) for _ in range(self._nthread)]
        # a persistent rollout object; with one thread (nthread=0 to MuJoCo) it steps on the calling thread
        self._pool = mj_rollout.Rollout(nthread=self._nthread if self._nthread > 1 else 0)
        self._pool.__enter__()
        # one contiguous chunk of worlds per thread: fewer pool tasks than MuJoCo's default of 10 per thread
        self._chunk = -(-n // self._nthread)

    def _setup_maths(self, seed: int) -> None:
        """The torch side: index tensors, per-world carried state, specs and the (compiled) maths."""
        cfg, n = self.cfg, self.num_envs
        self._qpos_slice = slice(1, 1 + self._nq)
        self._qvel_slice = slice(1 + self._nq, 1 + self._nq + self._nv)
        dev = self.device
        f32 = torch.float32
        self._joint_qpos_idx = torch.as_tensor(self.robot.qpos_adr, device=dev)
        self._joint_dof_idx = torch.as_tensor(self.robot.dof_adr, device=dev)
        self._joint_lower = torch.as_tensor(self.robot.joint_lower, dtype=f32, device=dev)
        self._joint_upper = torch.as_tensor(self.robot.joint_upper, dtype=f32, device=dev)
        self._target_xy = torch.tensor([cfg.target_distance, 0.0], dtype=f32, device=dev)
        self._action = torch.zeros(n, self._nu, dtype=f32, device=dev)
        self._prev_action = torch.zeros_like(self._action)
        self._potential = torch.zeros(n, dtype=f32, device=dev)
        self._streak = torch.zeros(n, dtype=torch.int64, device=dev)
        self._steps = torch.zeros(n, dtype=torch.int64, device=dev)
        self._rng = np.random.default_rng(seed)
        self._make_specs()
        self._term_names = tuple(self.behavior.weights)
        self._compute_fn = self._compiled_compute() if cfg.compile else self._compute
        self.set_seed(seed)

    def _choose_threads(self) -> int:
        """EnvConfig.nthread, or with 0 torch's thread count, cut to what the batch's physics can use."""
        cfg, n = self.cfg, self.num_envs
        if cfg.nthread:
            return max(1, min(cfg.nthread, n))
        most = max(1, min(torch.get_num_threads(), n))
        if most == 1 or cfg.min_physics_ms_per_thread == 0:
            return most
        ms = self.single_thread_physics_ms(enough_ms=most * cfg.min_physics_ms_per_thread)
        return max(1, min(most, int(ms // cfg.min_physics_ms_per_thread)))

    def single_thread_physics_ms(self, calls: int = 10, enough_ms: float = float("inf")) -> float:
        """Milliseconds one thread takes for a control step of every world in motion: worlds that have moved for
        a second of simulated time from the home pose under random controls (a fixed stream, so the figure does
        not depend on the env's seed; physics cost depends on contacts, and a robot in mid-air is cheap) are
        stepped `calls` times, or fewer once a step took `enough_ms` or more; the fastest step counts. The
        env's own state, buffers and random stream are left as they were."""
        m = self.robot.model
        n, sub, rng = self.num_envs, self.cfg.substeps, np.random.default_rng(0)

        def step(state: np.ndarray) -> tuple[np.ndarray, float]:
            k = len(state)
            ctrl = np.repeat(rng.uniform(-1.0, 1.0, size=(k, 1, self._nu)), sub, axis=1)
            out = np.empty((k, sub, self.robot.nstate))
            t0 = time.perf_counter()
            mj_rollout.rollout([m] * k, data, state, ctrl, skip_checks=True, nstep=sub, initial_warmstart=np.zeros(
                (k, self._nv)), state=out, sensordata=np.empty((k, sub, m.nsensordata)))  # fmt: skip
            return out[:, -1].copy(), 1e3 * (time.perf_counter() - t0)

        data = mujoco.MjData(m)
        moving = np.tile(self._template, (min(n, 8), 1))
        for _ in range(round(1.0 / self.control_dt)):
            moving, _ = step(moving)
        state, best = moving[np.arange(n) % len(moving)], float("inf")
        for _ in range(calls):
            state, ms = step(state)
            best = min(best, ms)
            if best >= enough_ms:
                break
        return best

    # ----------------------------------------------------------------- specs
    def _make_specs(self) -> None:
        contract.make_specs(self, self.robot, self.behavior.weights, reports_success=self.reports_success)

    # ----------------------------------------------------------------- state
    def _state_tensor(self) -> torch.Tensor:
        """The float32 physics state (N, nstate) that the observation/reward maths reads, cast from `_state`."""
        np.copyto(self._state32, self._state, casting="same_kind")
        return self._state32_t if self.device.type == "cpu" else self._state32_t.to(self.device)

    def _body_state(
        self,
        qpos: torch.Tensor,
        qvel: torch.Tensor,
        action: torch.Tensor,
        prev_action: torch.Tensor,
        prev_potential: torch.Tensor,
        streak: torch.Tensor,
    ) -> S.BodyState:
        return S.body_state(
            qpos,
            qvel,
            joint_qpos_idx=self._joint_qpos_idx,
            joint_dof_idx=self._joint_dof_idx,
            joint_lower=self._joint_lower,
            joint_upper=self._joint_upper,
            action=action,
            prev_action=prev_action,
            prev_potential=prev_potential,
            yaw_streak_s=streak.to(torch.float32) * self.control_dt,
            target_xy=self._target_xy,
            physics_dt=self.physics_dt,
            fall_height=self.fall_height,
        )

    def _sample_initial_states(self, idx: np.ndarray) -> None:
        """Home pose plus noise for the worlds in `idx` (joint angles stay inside their ranges)."""
        self._write_states(idx, self._initial_states(len(idx)))

    def _write_states(self, idx: np.ndarray, states: np.ndarray) -> None:
        """Set the full physics state (float64, one row per world) of the worlds in `idx`."""
        self._state[idx] = states

    def _initial_states(self, k: int) -> np.ndarray:
        """`k` reset states (k, nstate) from the env's random stream: the home pose, noisy joints and velocities."""
        scale = self.cfg.reset_noise_scale
        st = np.tile(self._template, (k, 1))
        qpos = st[:, self._qpos_slice]
        qvel = st[:, self._qvel_slice]
        adr = self.robot.qpos_adr
        noisy = qpos[:, adr] + self._rng.uniform(-scale, scale, size=(k, len(adr)))
        qpos[:, adr] = np.clip(noisy, self.robot.joint_lower, self.robot.joint_upper)
        qvel[:] = scale * self._rng.standard_normal(size=qvel.shape)
        return st

    # ----------------------------------------------------------------- EnvBase API
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.num_envs
        mask = None
        if tensordict is not None and "_reset" in tensordict.keys():
            mask = tensordict.get("_reset").reshape(n).to(torch.bool)
        idx_t = torch.arange(n, device=self.device) if mask is None else mask.nonzero().squeeze(-1)
        idx = idx_t.cpu().numpy()
        if len(idx):
            self._sample_initial_states(idx)
            self._action[idx_t] = 0.0
            self._prev_action[idx_t] = 0.0
            self._streak[idx_t] = 0
            self._steps[idx_t] = 0
        st = self._state_tensor()
        qpos, qvel = st[:, self._qpos_slice], st[:, self._qvel_slice]
        pos_xy = qpos[:, 0:2]
        self._potential[idx_t] = S.potential(pos_xy[idx_t], self._target_xy, self.physics_dt)
        s = self._body_state(qpos, qvel, self._action, self._prev_action, self._potential, self._streak)
        zeros = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        return TensorDict(
            {
                "observation": S.observation(s),
                "joint_pos": s.joint_pos,
                "step_count": self._steps[:, None].clone(),
                "reward_terms": TensorDict(
                    {k: torch.zeros(n, 1, device=self.device) for k in self._term_names}, batch_size=[n]
                ),
                "done": zeros,
                "terminated": zeros.clone(),
                "truncated": zeros.clone(),
            },
            batch_size=[n],
            device=self.device,
        )

    def _set_controls(self, action: torch.Tensor) -> None:
        """Check the action batch and write it, clipped to [-1, 1], into every substep's controls."""
        self._check_action_shape(action)
        a = self._finite_action_numpy(action)
        np.clip(a[:, None, :], -1.0, 1.0, out=self._ctrl)

    def _check_action_shape(self, action: torch.Tensor) -> None:
        contract.check_action_shape(action, self.num_envs, self.robot)

    # the action checks the Meta-World envs share (selfexp.envs.contract), where the MJX backend reaches them
    _finite_action_numpy = staticmethod(contract.finite_action_numpy)
    _nonfinite_action = staticmethod(contract.nonfinite_action)

    def _compute(
        self,
        state: torch.Tensor,
        action: torch.Tensor,
        action_buf: torch.Tensor,
        potential_buf: torch.Tensor,
        streak_buf: torch.Tensor,
        steps_buf: torch.Tensor,
    ) -> tuple[torch.Tensor, ...]:
        """Observation, rewards and flags from the physics state after a step (pure torch, compilable).

        The carried per-world state (last action, walk potential, wiggle streak, step count) is updated in place
        here, so that a compiled version does it inside its one fused kernel. Outputs come shaped as the step's
        TensorDict holds them: (N, 1) rewards and flags, and the reward terms as (T, N, 1)."""
        action = action.clamp(-1.0, 1.0)
        qpos = state[:, self._qpos_slice]
        qvel = state[:, self._qvel_slice]
        streak = R.update_streak(streak_buf, qvel[:, S.FREE_ANGVEL], self._params)
        s = self._body_state(qpos, qvel, action, action_buf, potential_buf, streak)
        terms = torch.stack(tuple(R.reward_terms(s, self.behavior).values()), dim=-1)
        reward = terms.sum(-1)
        steps = steps_buf + 1
        truncated = steps >= self.cfg.max_episode_steps
        if self.cfg.terminate_on_fall:
            terminated = s.fallen
            reward = torch.where(terminated, torch.full_like(reward, self.behavior.fall_reward), reward)
        else:
            terminated = torch.zeros_like(truncated)
        obs = S.observation(s)
        action_buf.copy_(action)
        potential_buf.copy_(s.potential)
        streak_buf.copy_(streak)
        steps_buf.copy_(steps)
        return (
            obs,
            s.joint_pos,
            terms.t()[..., None],
            reward[:, None],
            steps[:, None],
            (terminated | truncated)[:, None],
            terminated[:, None],
            truncated[:, None],
        )

    def _compiled_compute(self):
        """`_compute` traced once for this env's shapes and constants, and compiled by inductor.

        Traced with make_fx and handed to inductor directly rather than through torch.compile: the call then
        skips TorchDynamo's guards (about 40 us a step, a sixth of the env's own overhead at 64 worlds), and
        no guard is needed, because the graph belongs to this env and its shapes never change."""
        from torch._inductor import compile as inductor_compile
        from torch.fx.experimental.proxy_tensor import make_fx

        # example inputs in `_compute`'s order (an action batch, then the buffers), cloned so tracing leaves the
        # env's own buffers untouched
        example = tuple(
            t.clone()
            for t in (
                self._state_tensor(),
                self._action,
                self._action,
                self._potential,
                self._streak,
                self._steps,
            )
        )
        with torch.no_grad():
            graph = make_fx(lambda *args: self._compute(*args))(*example)
            return inductor_compile(graph, list(example))

    def _step_proc_data(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        """TorchRL's post-step fix-ups (reshape the reward, fill missing done keys) have nothing to do here:
        `_step` returns every key in its spec's shape. With `run_type_checks` on, TorchRL's checks run."""
        if self.run_type_checks:
            return super()._step_proc_data(next_tensordict)
        return next_tensordict

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action")
        self._set_controls(action)
        self._physics_step()
        state = self._stepped_state()
        # outside the compiled kernel: inductor, handed the traced graph, ordered this copy after the write to
        # `_action` that it must precede
        self._prev_action.copy_(self._action)
        obs, joint_pos, terms, reward, step_count, done, terminated, truncated = self._compute_fn(
            state,
            action.to(device=self.device, dtype=torch.float32),
            self._action,
            self._potential,
            self._streak,
            self._steps,
        )
        terms_td = TensorDict._new_unsafe(
            dict(zip(self._term_names, terms.unbind(0), strict=True)), batch_size=self.batch_size
        )
        return TensorDict._new_unsafe(
            {
                "observation": obs,
                "joint_pos": joint_pos,
                "step_count": step_count,
                "reward_terms": terms_td,
                "reward": reward,
                "done": done,
                "terminated": terminated,
                "truncated": truncated,
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _physics_step(self) -> None:
        """Advance every world by `substeps` physics steps under the controls in `self._ctrl`."""
        # the fast path: shapes are fixed at construction, so MuJoCo's checks and allocations are skipped
        self._pool.rollout(
            self._models,
            self._datas,
            self._state,
            self._ctrl,
            skip_checks=True,
            nstep=self.cfg.substeps,
            initial_warmstart=self._warmstart,
            state=self._out,
            sensordata=self._out_sens,
            chunk_size=self._chunk,
        )

    def _stepped_state(self) -> torch.Tensor:
        """The state after `_physics_step`, kept as the env's state and returned as `_state_tensor` does."""
        np.copyto(self._state, self._out[:, -1])
        return self._state_tensor()

    def _set_seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(seed)

    def close(self, *, raise_if_closed: bool = True) -> None:
        self._free_threads()
        super().close(raise_if_closed=raise_if_closed)

    def _free_threads(self) -> None:
        """Stop MuJoCo's thread pool and let go of the kept-awake cores (each once; safe on a half-built env)."""
        if getattr(self, "_pool", None) is not None:
            self._pool.__exit__(None, None, None)
            self._pool = None
        if getattr(self, "_holds_awake", False):
            self._holds_awake = False
            awake.release()

    # ----------------------------------------------------------------- helpers
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    def limit_physics_threads(self, k: int) -> None:
        """Step the worlds on at most `k` of the pool's threads from now on (the cores are shared with other
        processes); results do not change, since each world's physics is the same on any thread."""
        k = max(1, min(k, self._nthread))
        self._chunk = -(-self.num_envs // k)

    @property
    def physics_threads(self) -> int:
        """How many threads step the worlds (EnvConfig.nthread, or the automatic choice of nthread=0)."""
        return self._nthread
