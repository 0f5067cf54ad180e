"""The seven Meta-World v3 tasks with their task code batched in torch (robot=sawyer, robot.backend=batched).

`MetaWorldEnv` steps Meta-World's own envs one after the other: physics is a quarter of a step there, the rest is
each task's Python reward and observation. `BatchedMetaWorldEnv` keeps Meta-World's envs for the physics and the
resets (placements, hand reset, the task's initial positions) and does the rest for all worlds at once:

1. the hand's mocap move and the gripper's controls, as Meta-World's `set_xyz_action` computes them;
2. each world's 5 substeps and Meta-World's `mj_forward` after them on its own MjData, the worlds split into slices
   over the allowed cores (this process and worker processes, which write the poses into shared memory:
   selfexp.envs.worker_pool);
3. the observation (frame stack, clipping to the observation space) here, and each task's v2 reward, success flag
   and info terms as batched torch functions, in float64 as Meta-World computes them (selfexp.envs.metaworld_tasks).

`tests/test_metaworld_batched.py` replays trajectories of Meta-World's own envs (its scripted expert policies, so
that grasps and successes happen, and random actions, across resets) and requires observations, rewards, success
flags and info terms to equal Meta-World's within 1e-6 at every step. Speed: docs/metaworld.md.
"""

from __future__ import annotations

import os

import numpy as np
import torch
from scipy.spatial.transform import Rotation
from tensordict import TensorDictBase

from selfexp.envs.metaworld import EPISODE_STEPS, INFO_TERMS, MetaWorldEnv
from selfexp.envs.metaworld_tasks import F64, TASKS, Frame, norm, task_reads
from selfexp.envs.worker_pool import WorkerPool


class BatchedMetaWorldEnv(MetaWorldEnv):
    """N worlds of one Meta-World task, robot.backend=batched: the task code in batched torch, the physics of
    slices of worlds on every allowed core (this process and `cores - 1` worker processes).

    Same specs, seeds, placements and results as MetaWorldEnv (tests/test_metaworld_batched.py)."""

    def __init__(
        self,
        task: str,
        num_envs: int = 1,
        seed: int = 0,
        max_episode_steps: int = EPISODE_STEPS,
        device: str = "cpu",
        workers: int | None = None,
    ):
        if task not in TASKS:
            raise ValueError(f"Meta-World task {task!r}: choose one of {', '.join(sorted(TASKS))}")
        cores = len(os.sched_getaffinity(0))
        nworkers = max(0, min(cores - 1 if workers is None else workers, num_envs - 1))
        bounds = np.linspace(0, num_envs, nworkers + 2).round().astype(int)
        self._slices = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
        self._pool: WorkerPool | None = None
        super().__init__(
            task, num_envs=num_envs, seed=seed, max_episode_steps=max_episode_steps, device=device
        )
        n = self.num_envs
        self.code = TASKS[task]
        m = self._worlds[0].model
        try:
            self._pool = WorkerPool(task, seed, self._slices, m.nq, self._worlds)
        except BaseException:
            self.close(raise_if_closed=False)
            raise
        bodies, sites, geoms = task_reads(self.code)
        self._body = {b: j for j, b in enumerate(bodies)}
        self._site = {s_: j for j, s_ in enumerate(sites)}
        self._geom = {g: j for j, g in enumerate(geoms)}
        self._prev = torch.zeros(n, 18, dtype=F64)
        self._const = {k: torch.zeros(n, 3, dtype=F64) for k in self.code.constants}
        if task == "hammer-v3":
            self._const["nail_qpos_adr"] = torch.tensor(int(m.jnt_qposadr[m.joint("NailSlideJoint").id]))
        space = self._worlds[0].sawyer_observation_space
        self._obs_low, self._obs_high = torch.from_numpy(space.low), torch.from_numpy(space.high)
        self._offset = torch.tensor(self.code.offset, dtype=F64)
        self.set_seed(seed)

    # ----------------------------------------------------------------- the worlds of this process and the workers
    def _own_worlds(self, n: int) -> range:
        return range(*self._slices[0])

    def _set_seed(self, seed: int | None) -> None:
        if self._pool is None:  # MetaWorldEnv.__init__ seeds before the workers exist; set again below
            return
        self._pool.seed(0 if seed is None else int(seed))

    def _reset_worlds(self, idx: list[int]) -> None:
        for i, r in self._pool.reset(idx).items():
            self._obs[i] = r["obs"]
            self._prev[i] = torch.from_numpy(r["prev"])
            for k, v in r["constants"].items():
                self._const[k][i] = torch.from_numpy(v)

    def _joint_pos(self) -> torch.Tensor:
        return torch.from_numpy(self._pool.out["joint_pos"].astype(np.float32)).to(self.device)

    # ----------------------------------------------------------------- the batched step
    def _frame(self, a: np.ndarray) -> Frame:
        """What the task code reads after the step (Meta-World's _get_obs, clipped as in its step)."""
        n, o = self.num_envs, self._pool.out
        body = lambda name: torch.from_numpy(o["body_pos"][:, self._body[name]])  # noqa: E731
        site = lambda name: torch.from_numpy(o["site_pos"][:, self._site[name]])  # noqa: E731
        grip = (norm(body("rightclaw") - body("leftclaw")) / 0.1).clamp(0.0, 1.0)
        objects = torch.zeros(n, 14, dtype=F64)
        for j, ((kind, name), (qkind, qname)) in enumerate(
            zip(self.code.positions, self.code.quats, strict=True)
        ):
            if kind == "body":
                pos = body(name)
            elif kind == "site":
                pos = site(name)
            else:
                pos = torch.from_numpy(o["geom_pos"][:, self._geom[name]])
            if j == 0:
                pos = pos + self._offset
            if qkind == "body":
                quat = torch.from_numpy(o["body_quat"][:, self._body[qname]])
            elif qkind == "zero":
                quat = torch.zeros(n, 4, dtype=F64)
            else:
                mats = (
                    o["body_mat"][:, self._body[qname]]
                    if qkind == "body_mat"
                    else o["geom_mat"][:, self._geom[qname]]
                )
                quat = torch.from_numpy(Rotation.from_matrix(mats.reshape(n, 3, 3)).as_quat())
            objects[:, 7 * j : 7 * j + 3], objects[:, 7 * j + 3 : 7 * j + 7] = pos, quat
        curr = torch.cat([body("hand"), grip[:, None], objects], dim=1)
        obs = torch.cat([curr, self._prev, self._const["_target_pos"]], dim=1)
        self._prev = curr
        return Frame(
            obs=torch.minimum(torch.maximum(obs, self._obs_low), self._obs_high),
            action=torch.from_numpy(a.copy()),
            tcp=(site("rightEndEffector") + site("leftEndEffector")) / 2.0,
            left_pad=body("leftpad"),
            right_pad=body("rightpad"),
            sites={s_: site(s_) for s_ in self.code.sites},
            qpos=torch.from_numpy(o["qpos"].copy()),
            touching=torch.from_numpy(o["touching"].copy()) if self.code.needs_contacts else None,
            c=self._const,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        a = self._checked_action(tensordict.get("action"))
        self._pool.step(a)
        frame = self._frame(a)
        out = self.code.reward(frame)
        self._obs[:] = frame.obs.numpy()
        # float64, as Meta-World computes them (what the exactness test compares)
        self.last_obs64, self.last_terms64 = frame.obs, out
        f32 = lambda v: v.to(torch.float32).numpy()  # noqa: E731
        terms = np.stack([f32(out[k].to(F64)) for k in INFO_TERMS])
        return self._step_out(f32(out["reward"]), out["success"].to(torch.bool).numpy(), terms)

    def close(self, *, raise_if_closed: bool = True) -> None:
        if getattr(self, "_pool", None) is not None:
            self._pool.close()
            self._pool = None
        if hasattr(self, "_worlds"):
            super().close(raise_if_closed=raise_if_closed)

    @property
    def physics_threads(self) -> int:
        """Slices of worlds step on this many cores (this process and its workers)."""
        return len(self._slices)
