"""The physics of a batched Meta-World env's worlds, in slices: the first slice in the env's own process, the others
in worker processes (spawned, one per further allowed core), each slice stepping Meta-World's own envs exactly as
Meta-World does and writing the poses the task code reads (selfexp.envs.metaworld_tasks) into shared memory.

Why not `mujoco.rollout`: it neither takes the constraint solver's warm start from the data nor returns it, so every
control step would start cold; contact-rich tasks then leave Meta-World's trajectories (1e-3 within 200 steps in
peg-unplug-side).
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
from multiprocessing import shared_memory

import mujoco
import numpy as np
from metaworld.sawyer_xyz_env import SawyerXYZEnv

from selfexp.envs.metaworld import task_benchmark, task_world, world_seed
from selfexp.envs.metaworld_tasks import TASKS, task_reads
from selfexp.robots import SAWYER_ARM_JOINTS

# Meta-World's frame skip (SawyerXYZEnv(frame_skip=5))
FRAME_SKIP = 5
# the hand's fixed orientation (SawyerXYZEnv.set_xyz_action)
MOCAP_QUAT = np.array([1.0, 0.0, 1.0, 0.0])


def layout_of(task: str, n: int, nq: int) -> dict[str, tuple[tuple[int, ...], str]]:
    """Shape and dtype of every array the worlds write for the task code (rows = worlds)."""
    bodies, sites, geoms = task_reads(TASKS[task])
    nb, ns, ng = len(bodies), len(sites), len(geoms)
    return {
        "action": ((n, 4), "float32"),
        "body_pos": ((n, nb, 3), "float64"),
        "body_quat": ((n, nb, 4), "float64"),
        "body_mat": ((n, nb, 9), "float64"),
        "site_pos": ((n, ns, 3), "float64"),
        "geom_pos": ((n, max(ng, 1), 3), "float64"),
        "geom_mat": ((n, max(ng, 1), 9), "float64"),
        "qpos": ((n, nq), "float64"),
        "touching": ((n,), "bool"),
        "joint_pos": ((n, 7), "float64"),
    }


class Worlds:
    """Meta-World's envs of the worlds [lo, hi) of a batched env: their resets and their physics, exactly as
    Meta-World steps them, writing the poses the task code reads into the env's shared arrays (`out`)."""

    def __init__(self, task: str, seed: int, lo: int, hi: int, out: dict[str, np.ndarray], worlds=None):
        if worlds is None:
            mt1 = task_benchmark(task, seed)
            worlds = [task_world(mt1, task, world_seed(seed, i)) for i in range(lo, hi)]
        self.worlds, self.lo, self.hi, self.out = worlds, lo, hi, out
        self.code = TASKS[task]
        w0 = worlds[0]
        m = w0.model
        if w0.reward_function_version != "v2" or w0.frame_skip != FRAME_SKIP:
            raise ValueError(
                f"{task}: the batched task code is Meta-World's v2 reward with frame skip {FRAME_SKIP}"
            )
        bodies, sites, geoms = task_reads(self.code)
        self.bodies = np.array([m.body(b).id for b in bodies])
        self.sites = np.array([m.site(s_).id for s_ in sites])
        self.geoms = np.array([m.geom(g).id for g in geoms] or [0])
        self.arm = np.array([m.jnt_qposadr[m.joint(j).id] for j in SAWYER_ARM_JOINTS])
        self.action_scale = np.float32(w0.action_scale)  # float32 maths on a float32 action, as Meta-World's
        self.mocap_low, self.mocap_high = np.asarray(w0.mocap_low), np.asarray(w0.mocap_high)
        self.mocap = np.zeros((hi - lo, 3))
        if self.code.needs_contacts:
            self.pads = (m.geom("leftpad_geom").id, m.geom("rightpad_geom").id)
            self.main_geom = w0._get_id_main_object()

    def seed(self, seed: int) -> None:
        for i, w in zip(range(self.lo, self.hi), self.worlds, strict=True):
            w.seed(world_seed(seed, i))

    def reset(self, i: int) -> dict:
        """SawyerXYZEnv.reset of world i without the physics that Meta-World throws away.

        Meta-World's reset runs the task's reset_model twice: once from the episode's last state, then again
        after gymnasium's mj_resetData. The first run's hand reset (250 substeps, half of a reset's cost) is
        wiped by mj_resetData; what survives of the first run (its placement draw and the model writes made from
        it) does not depend on that physics, so it is skipped. The exactness test covers resets."""
        w = self.worlds[i - self.lo]
        w.curr_path_length = 0
        # an instance attribute shadows the task's method in the first run only (some tasks read init_tcp there;
        # the second run sets it from the real hand reset)
        w._reset_hand = lambda steps=50: setattr(w, "init_tcp", w.tcp_center)
        try:
            w.reset_model()
        finally:
            del w._reset_hand
        obs, _ = super(SawyerXYZEnv, w).reset()
        w._prev_obs = obs[:18].copy()
        obs[18:36] = w._prev_obs
        self.mocap[i - self.lo] = w.data.mocap_pos[0]
        self._write(i, w.data)
        consts = {k: np.asarray(getattr(w, k), dtype=np.float64) for k in self.code.constants}
        return {"obs": obs.astype(np.float64), "prev": w._prev_obs.astype(np.float64), "constants": consts}

    def step(self) -> None:
        """Meta-World's set_xyz_action and do_simulation for each world, then its mj_forward.

        The substeps run on each world's own MjData, one world after the other. `mujoco.rollout` would run them
        on threads, but it neither takes the constraint solver's warm start (qacc_warmstart) from the data nor
        returns it, and Meta-World's trajectories depend on it: started cold at every step, contact-rich tasks
        drift from Meta-World's by ~1e-3 within 200 steps (peg-unplug-side), and so does skipping the mj_forward
        (it refreshes the warm start). Other cores step other slices in worker processes."""
        lo, hi = self.lo, self.hi
        a = self.out["action"][lo:hi]
        self.mocap = np.clip(self.mocap + a[:, :3] * self.action_scale, self.mocap_low, self.mocap_high)
        for k, w in enumerate(self.worlds):
            m, d = w.model, w.data
            d.mocap_pos[0] = self.mocap[k]
            d.mocap_quat[0] = MOCAP_QUAT
            d.ctrl[0], d.ctrl[1] = a[k, 3], -a[k, 3]
            mujoco.mj_step(m, d, nstep=FRAME_SKIP)
            mujoco.mj_forward(m, d)
            w.curr_path_length += 1
            self._write(lo + k, d)

    def _write(self, i: int, d: mujoco.MjData) -> None:
        o, b, g = self.out, self.bodies, self.geoms
        o["body_pos"][i] = d.xpos[b]
        o["body_quat"][i] = d.xquat[b]
        o["body_mat"][i] = d.xmat[b]
        o["site_pos"][i] = d.site_xpos[self.sites]
        o["geom_pos"][i] = d.geom_xpos[g]
        o["geom_mat"][i] = d.geom_xmat[g]
        o["qpos"][i] = d.qpos
        o["joint_pos"][i] = d.qpos[self.arm]
        if self.code.needs_contacts:
            o["touching"][i] = self._touching(d)

    def _touching(self, d: mujoco.MjData) -> bool:
        """SawyerXYZEnv.touching_object of the main object: both pads' summed contact forces on it are > 0."""
        con = d.contact
        geoms, adr = con.geom[: d.ncon], con.efc_address[: d.ncon]
        on_obj = (geoms == self.main_geom).any(axis=1)
        forces = [d.efc_force[adr[on_obj & (geoms == pad).any(axis=1)]].sum() for pad in self.pads]
        return bool(forces[0] > 0 and forces[1] > 0)


def _attach(
    names: dict[str, str], layout: dict
) -> tuple[list[shared_memory.SharedMemory], dict[str, np.ndarray]]:
    blocks = {k: shared_memory.SharedMemory(name=names[k]) for k in layout}
    arrays = {k: np.ndarray(shape, dtype=dt, buffer=blocks[k].buf) for k, (shape, dt) in layout.items()}
    return list(blocks.values()), arrays


def _serve(conn, task: str, seed: int, lo: int, hi: int, names: dict[str, str], layout: dict) -> None:
    """A worker process: the worlds [lo, hi), driven by the env through `conn` (step, reset, seed, close)."""
    try:
        blocks, out = _attach(names, layout)
        worlds = Worlds(task, seed, lo, hi, out)
        conn.send(("ok", None))
    except Exception as e:  # noqa: BLE001 - reported to the env, which raises it in one line
        conn.send(("error", f"{type(e).__name__}: {e}"))
        return
    while True:
        try:
            cmd, arg = conn.recv()
        except EOFError:
            break
        if cmd == "close":
            break
        try:
            if cmd == "step":
                worlds.step()
                conn.send(("ok", None))
            elif cmd == "reset":
                conn.send(("ok", [worlds.reset(i) for i in arg]))
            elif cmd == "seed":
                worlds.seed(arg)
                conn.send(("ok", None))
        except Exception as e:  # noqa: BLE001
            conn.send(("error", f"{type(e).__name__}: {e}"))
    for w in worlds.worlds:
        w.close()
    del out
    for b in blocks:
        b.close()


class WorkerPool:
    """The worlds [0, N) of one task in `slices`: the first stepped here (on the env's own Meta-World envs,
    `local_worlds`), each other in a worker process; `out` holds every world's poses after a reset or a step."""

    def __init__(self, task: str, seed: int, slices: list[tuple[int, int]], nq: int, local_worlds: list):
        self.slices = slices
        self._conns, self._procs, self._blocks = [], [], []
        self.out: dict[str, np.ndarray] = {}
        try:
            self._start(task, seed, nq, local_worlds)
        except BaseException:
            self.close()
            raise

    def _start(self, task: str, seed: int, nq: int, local_worlds: list) -> None:
        layout = layout_of(task, self.slices[-1][1], nq)
        for k, (shape, dt) in layout.items():
            size = max(1, int(np.prod(shape)) * np.dtype(dt).itemsize)
            self._blocks.append((k, shared_memory.SharedMemory(create=True, size=size)))
        names = {k: b.name for k, b in self._blocks}
        self.out = {k: np.ndarray(shape, dtype=dt, buffer=dict(self._blocks)[k].buf) for k, (shape, dt) in
                    layout.items()}  # fmt: skip
        self._local = Worlds(task, seed, *self.slices[0], self.out, worlds=local_worlds)
        ctx = mp.get_context("spawn")
        for lo, hi in self.slices[1:]:
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_serve, args=(child, task, seed, lo, hi, names, layout), daemon=True)
            proc.start()
            child.close()  # the worker's end: a worker that dies then reads as EOF here
            self._conns.append(parent)
            self._procs.append(proc)
        for conn, sl in zip(self._conns, self.slices[1:], strict=True):
            self._answer(conn, sl)

    def _ask(self, message: tuple, which=None) -> None:
        """Send `message` to every worker (or to those of `which`: their indices)."""
        for k, (conn, sl) in enumerate(zip(self._conns, self.slices[1:], strict=True)):
            if which is None or k in which:
                try:
                    conn.send(message)
                except (BrokenPipeError, OSError):
                    raise RuntimeError(
                        f"the Meta-World worker of worlds {sl[0]}-{sl[1] - 1} exited"
                    ) from None

    @staticmethod
    def _answer(conn, sl: tuple[int, int]):
        try:
            status, value = conn.recv()
        except (EOFError, OSError):
            raise RuntimeError(f"the Meta-World worker of worlds {sl[0]}-{sl[1] - 1} exited") from None
        if status == "error":
            raise RuntimeError(f"the Meta-World worker of worlds {sl[0]}-{sl[1] - 1} failed: {value}")
        return value

    def seed(self, seed: int) -> None:
        """Reseed every world's placement generator (world i from SeedSequence(seed) with spawn key i)."""
        self._ask(("seed", seed))
        self._local.seed(seed)
        for conn, sl in zip(self._conns, self.slices[1:], strict=True):
            self._answer(conn, sl)

    def reset(self, idx: list[int]) -> dict[int, dict]:
        """Meta-World's resets of the worlds `idx`: each one's observation, previous frame and episode constants."""
        remote = [[i for i in idx if lo <= i < hi] for lo, hi in self.slices[1:]]
        for k, ids in enumerate(remote):
            if ids:
                self._ask(("reset", ids), which={k})
        results = {i: self._local.reset(i) for i in idx if i < self.slices[0][1]}
        for conn, ids, sl in zip(self._conns, remote, self.slices[1:], strict=True):
            if ids:
                results.update(zip(ids, self._answer(conn, sl), strict=True))
        return results

    def step(self, action: np.ndarray) -> None:
        """One control step of every world under `action` (N, 4); the poses land in `out`."""
        self.out["action"][:] = action
        self._ask(("step", None))
        self._local.step()
        for conn, sl in zip(self._conns, self.slices[1:], strict=True):
            self._answer(conn, sl)

    def close(self) -> None:
        """Stop the workers and free the shared memory (each once)."""
        for conn in self._conns:
            with contextlib.suppress(BrokenPipeError, OSError):  # a worker already gone
                conn.send(("close", None))
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
        self._conns, self._procs = [], []
        self.out = {}
        for _, b in self._blocks:
            b.close()
            b.unlink()
        self._blocks = []
