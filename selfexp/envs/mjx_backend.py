"""The batched env on MuJoCo XLA (EnvConfig.backend="mjx"): physics on jax's device, the same torch maths.

The N worlds live in one batched `mjx.Data` on the jax device of the env's torch device (jax's CPU for
`device=cpu`, the matching GPU for `device=cuda[:i]`). A control step is one jitted call: every world takes
`substeps` `mjx.step`s (vmapped over worlds) from a zeroed solver warm start, as BatchedMujocoEnv does, and
returns the float32 (time, qpos, qvel, act) rows that the observation and reward maths reads. Actions go to
jax and states come back to torch through DLPack, zero-copy on the same device, so a step moves no data
through the host. Resets draw their states from the env's numpy stream as the C backend does (the same seed
gives the same initial states on both) and send the (N, nstate) rows to the device once per reset.

Physics runs in jax's default precision, float32 (MuJoCo C: float64), and MJX is a different implementation
(its own contact frames and solver loop), so trajectories agree with the C backend only for a while: see
docs/gpu.md and tests/test_engine_mjx.py for the measured differences.
"""

from __future__ import annotations

import functools
import logging
import os
from typing import Any

import numpy as np
import torch

from selfexp.envs.batched import BatchedMujocoEnv


@functools.cache
def _jax() -> tuple[Any, Any, Any]:
    """jax, jax.numpy and mujoco.mjx (the `gpu` extra); EnvConfig has checked that they are installed."""
    # jax takes 75 % of a GPU's memory when its GPU backend starts, which would leave the torch learner on the
    # same GPU short: allocate as needed instead (unless the user set it)
    os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")
    import jax

    # jax logs a warning for every platform it looks for and does not find (TPU on every machine here)
    logging.getLogger("jax._src.xla_bridge").setLevel(logging.ERROR)
    import jax.numpy as jnp
    from mujoco import mjx

    return jax, jnp, mjx


@functools.cache
def _programs() -> tuple[Any, Any]:
    """The jitted control step and state write, shared by every env of the process (jax caches one compiled
    program per model structure, batch size and substep count)."""
    jax, jnp, mjx = _jax()

    def rows(d) -> Any:
        """The float32 physics state (N, nstate) in mjSTATE_FULLPHYSICS order, what the torch maths reads."""
        parts = (d.time[:, None], d.qpos, d.qvel, d.act)
        return jnp.concatenate([p.astype(jnp.float32) for p in parts], axis=1)

    def one_world(m, d, ctrl, substeps):
        d = d.replace(ctrl=ctrl, qacc_warmstart=jnp.zeros_like(d.qacc_warmstart))
        return jax.lax.fori_loop(0, substeps, lambda _, x: mjx.step(m, x), d)

    @functools.partial(jax.jit, static_argnums=3, donate_argnums=1)
    def control_step(m, d, ctrl, substeps):
        d = jax.vmap(one_world, in_axes=(None, 0, 0, None))(m, d, ctrl.astype(d.ctrl.dtype), substeps)
        return d, rows(d)

    @functools.partial(jax.jit, donate_argnums=0)
    def write(d, states, mask):
        nq, nv = d.qpos.shape[1], d.qvel.shape[1]
        new = {
            "time": states[:, 0],
            "qpos": states[:, 1 : 1 + nq],
            "qvel": states[:, 1 + nq : 1 + nq + nv],
            "act": states[:, 1 + nq + nv :],
        }

        def pick(name):
            old = getattr(d, name)
            keep = mask.reshape(mask.shape + (1,) * (old.ndim - 1))
            return jnp.where(keep, new[name].astype(old.dtype), old)

        d = d.replace(**{name: pick(name) for name in new})
        return d, rows(d)

    return control_step, write


def jax_device(device: torch.device) -> Any:
    """The jax device of a torch device (cpu, or cuda[:i] where jax has its CUDA plugin), or a one-line error.

    The first env of a process picks jax's platforms, unless JAX_PLATFORMS did: `cpu` alone for a CPU env (jax
    then leaves a GPU to torch, and the CUDA plugin of the `gpu` extra does not probe for a driver on machines
    without one, which it reports with a traceback), `cuda,cpu` for a GPU env."""
    jax = _jax()[0]
    try:
        from jax._src import xla_bridge

        choose = not xla_bridge.backends_are_initialized() and not jax.config.jax_platforms
    except (ImportError, AttributeError):  # another jax: leave jax's own choice
        choose = False
    if choose:
        jax.config.update("jax_platforms", "cpu" if device.type == "cpu" else "cuda,cpu")
    if device.type == "cpu":
        return jax.devices("cpu")[0]
    try:
        gpus = jax.devices("cuda")
    except RuntimeError:
        raise ValueError(
            f"backend=mjx on device={device}: jax sees no CUDA GPU (jax {jax.__version__}, devices: "
            f"{', '.join(map(str, jax.devices()))}); install the `gpu` extra on a CUDA machine or use device=cpu"
        ) from None
    index = device.index or 0
    if index >= len(gpus):
        raise ValueError(f"backend=mjx on device={device}: jax sees {len(gpus)} CUDA GPU(s)")
    return gpus[index]


class MjxBatchedEnv(BatchedMujocoEnv):
    """BatchedMujocoEnv with its physics on MuJoCo XLA; everything but the physics state is the base class's."""

    def _setup_physics(self) -> None:
        jax, jnp, mjx = _jax()
        m, n = self.robot.model, self.num_envs
        if self.robot.nstate != 1 + m.nq + m.nv + m.na:
            raise ValueError(
                f"backend=mjx: robot {self.cfg.robot!r} has plugin state, which MJX does not step"
            )
        self._jax_device = jax_device(self.device)
        self._control_step, self._write = _programs()
        try:
            self._mx = mjx.put_model(m, device=self._jax_device)
        except NotImplementedError as e:
            raise ValueError(f"backend=mjx: MJX cannot step robot {self.cfg.robot!r}: {e}") from None
        one = mjx.make_data(self._mx, device=self._jax_device)
        self._d = jax.tree_util.tree_map(lambda x: jnp.repeat(x[None], n, axis=0), one)
        # no MuJoCo thread pool: XLA runs the worlds on its own threads (CPU) or the GPU
        self._pool, self._nthread, self._chunk = None, 1, n
        self._write_states(np.arange(n), np.tile(self._template, (n, 1)))

    def _write_states(self, idx: np.ndarray, states: np.ndarray) -> None:
        jax, jnp, _ = _jax()
        full = np.zeros((self.num_envs, self.robot.nstate))
        full[idx] = states
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[idx] = True
        put = functools.partial(jax.device_put, device=self._jax_device)
        self._d, rows = self._write(self._d, put(full.astype(self._d.qpos.dtype)), put(mask))
        self._state_t = torch.from_dlpack(rows)

    def _state_tensor(self) -> torch.Tensor:
        """The float32 state rows of the last step or reset, a DLPack view of jax's buffer on the env's device."""
        return self._state_t

    def _set_controls(self, action: torch.Tensor) -> None:
        self._check_action_shape(action)
        a = action.detach().to(device=self.device, dtype=torch.float32)
        if self.device.type == "cpu":
            self._finite_action_numpy(a)
        else:
            # one device-to-host sync of a flag per step (the C backend's check reads the whole batch)
            bad = ~torch.isfinite(a).all(-1)
            if bad.any():
                raise self._nonfinite_action(bad.nonzero().squeeze(-1).tolist())
        self._ctrl_j = _jax()[0].dlpack.from_dlpack(a.clamp(-1.0, 1.0))

    def _physics_step(self) -> None:
        self._d, self._rows = self._control_step(self._mx, self._d, self._ctrl_j, self.cfg.substeps)

    def _stepped_state(self) -> torch.Tensor:
        self._state_t = torch.from_dlpack(self._rows)
        return self._state_t
