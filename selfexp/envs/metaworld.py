"""Meta-World v3 Sawyer tasks as one TorchRL environment of N worlds (robot=sawyer).

Each world is Meta-World's own task env, stepped one after the other in Python: rewards, success flags and
observations are Meta-World's, unchanged. Every reset draws a new object and goal placement (Continual World's
`random_init_all`), from each world's own generator seeded through our seed (`SawyerXYZEnv.seed` with
`seeded_rand_vec`; Meta-World's `reset(seed=...)` ignores its seed, and without `seeded_rand_vec` placements
come from numpy's global generator). Episodes end on the time limit only, reported as `truncated`.
"""

from __future__ import annotations

import warnings

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.envs import EnvBase

from selfexp.config.behavior import METAWORLD_TASKS
from selfexp.envs import contract
from selfexp.robot_kinds import ARM
from selfexp.robots import SawyerArm
from selfexp.seeds import world_seed

# what Meta-World's own step allows before it refuses to go on without a reset (SawyerXYZEnv.max_path_length)
MAX_PATH_LENGTH = 500
# Continual World's episode length (continualworld/envs.py)
EPISODE_STEPS = 200
# Meta-World's frame_skip x timestep: 5 x 2.5 ms
CONTROL_DT = 0.0125
# the reward's components Meta-World reports in `info`, logged beside the reward (never summed into it)
INFO_TERMS = ("grasp_reward", "in_place_reward", "near_object", "grasp_success", "obj_to_target")


def task_benchmark(task: str, seed: int):
    """Meta-World's MT1 benchmark object of one task (~1 s: it builds its 50 placements)."""
    import metaworld

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's passive-checker warnings about Meta-World's spaces
        return metaworld.MT1(task, seed=seed)


def task_world(mt1, task: str, seed: int):
    """One goal-observable Meta-World env of `task` that draws a new placement from its own seeded generator at
    every reset (the classic API; Continual World's random_init_all sets `_freeze_rand_vec = False`)."""
    env = mt1.train_classes[task]()
    env.set_task(mt1.train_tasks[0])  # goal observable (the MT/CW setting) and the first placement
    env._freeze_rand_vec = False
    env.seeded_rand_vec = True
    env.seed(seed)
    return env


class MetaWorldEnv(EnvBase):
    """N worlds of one Meta-World task, batch_size=[N]; float32 observations, Meta-World's reward and success
    (a contract.RobotEnv)."""

    # Meta-World's info["success"] of every step, and the episode's (contract.SUCCESS_KEYS)
    reports_success = ARM.reports_success

    def __init__(
        self,
        task: str,
        num_envs: int = 1,
        seed: int = 0,
        max_episode_steps: int = EPISODE_STEPS,
        device: str = "cpu",
    ):
        tasks = sorted(METAWORLD_TASKS.values())
        if task not in tasks:
            raise ValueError(f"Meta-World task {task!r}: choose one of {', '.join(tasks)}")
        if not 1 <= max_episode_steps <= MAX_PATH_LENGTH:
            raise ValueError(
                f"max_episode_steps={max_episode_steps}: Meta-World episodes last 1 to {MAX_PATH_LENGTH} steps"
            )
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        super().__init__(device=torch.device(device), batch_size=torch.Size([num_envs]))
        self.task = task
        self.num_envs = n = num_envs
        self.max_episode_steps = max_episode_steps
        self.control_dt = CONTROL_DT
        mt1 = task_benchmark(task, seed)
        self._worlds = [task_world(mt1, task, world_seed(seed, i)) for i in self._own_worlds(n)]
        self.robot = SawyerArm.from_model(self._worlds[0].model)
        self._steps = np.zeros(n, dtype=np.int64)
        self._episode_success = np.zeros(n, dtype=bool)
        self._obs = np.zeros((n, self.robot.obs_dim), dtype=np.float32)
        self._make_specs()
        self.set_seed(seed)

    # ----------------------------------------------------------------- specs
    def _make_specs(self) -> None:
        # Meta-World's reward, and the parts of it its info reports
        terms = ("metaworld", *INFO_TERMS)
        contract.make_specs(self, self.robot, terms, reports_success=self.reports_success)

    # ----------------------------------------------------------------- helpers
    def _joint_pos(self) -> torch.Tensor:
        adr = self.robot.qpos_adr
        q = np.stack([w.data.qpos[adr] for w in self._worlds]).astype(np.float32)
        return torch.from_numpy(q).to(self.device)

    def _td(self, fields: dict) -> TensorDict:
        return TensorDict(fields, batch_size=self.batch_size, device=self.device)

    # ----------------------------------------------------------------- EnvBase API
    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n = self.num_envs
        if tensordict is not None and "_reset" in tensordict.keys():
            idx = tensordict.get("_reset").reshape(n).cpu().numpy().nonzero()[0]
        else:
            idx = np.arange(n)
        self._reset_worlds([int(i) for i in idx])
        self._steps[idx] = 0
        self._episode_success[idx] = False
        zeros = torch.zeros(n, 1, dtype=torch.bool, device=self.device)
        terms = {k: torch.zeros(n, 1, device=self.device) for k in ("metaworld", *INFO_TERMS)}
        return self._td(
            {
                "observation": torch.from_numpy(self._obs.copy()).to(self.device),
                "joint_pos": self._joint_pos(),
                "step_count": torch.from_numpy(self._steps[:, None].copy()).to(self.device),
                "success": zeros.clone(),
                "episode_success": torch.from_numpy(self._episode_success[:, None].copy()).to(self.device),
                "reward_terms": TensorDict(terms, batch_size=[n], device=self.device),
                "done": zeros,
                "terminated": zeros.clone(),
                "truncated": zeros.clone(),
            }
        )

    def _own_worlds(self, n: int) -> range:
        """The worlds this process builds Meta-World envs for (all of them here)."""
        return range(n)

    def _reset_worlds(self, idx: list[int]) -> None:
        """Meta-World's own resets of the worlds `idx` (new placements from their generators)."""
        for i in idx:
            self._obs[i], _ = self._worlds[i].reset()

    def _checked_action(self, action: torch.Tensor) -> np.ndarray:
        """The action as Meta-World receives it (float32, clipped to [-1, 1]), or a one-line error."""
        contract.check_action_shape(action, self.num_envs, self.robot)
        return np.clip(contract.finite_action_numpy(action), -1.0, 1.0)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        n = self.num_envs
        a = self._checked_action(tensordict.get("action"))
        reward = np.zeros(n, dtype=np.float32)
        success = np.zeros(n, dtype=bool)
        info_terms = np.zeros((len(INFO_TERMS), n), dtype=np.float32)
        for i, w in enumerate(self._worlds):
            obs, r, _, _, info = w.step(a[i])
            self._obs[i] = obs
            reward[i] = r
            success[i] = bool(info["success"])
            info_terms[:, i] = [float(info[k]) for k in INFO_TERMS]
        return self._step_out(reward, success, info_terms)

    def _step_out(self, reward: np.ndarray, success: np.ndarray, info_terms: np.ndarray) -> TensorDictBase:
        """The step's tensordict from this step's rewards (N,), success flags (N,) and info terms
        (len(INFO_TERMS), N), with self._obs already holding the observations; counts the step."""
        n, dev = self.num_envs, self.device
        self._steps += 1
        self._episode_success |= success
        truncated = torch.from_numpy(self._steps >= self.max_episode_steps)[:, None].to(dev)
        reward_t = torch.from_numpy(np.asarray(reward, dtype=np.float32))[:, None].to(dev)
        terms = {"metaworld": reward_t, **{k: torch.from_numpy(np.asarray(v, dtype=np.float32))[:, None].to(dev)
                                           for k, v in zip(INFO_TERMS, info_terms, strict=True)}}  # fmt: skip
        return self._td(
            {
                "observation": torch.from_numpy(self._obs.copy()).to(dev),
                "joint_pos": self._joint_pos(),
                "step_count": torch.from_numpy(self._steps[:, None].copy()).to(dev),
                "success": torch.from_numpy(success)[:, None].to(dev),
                "episode_success": torch.from_numpy(self._episode_success[:, None].copy()).to(dev),
                "reward_terms": TensorDict(terms, batch_size=[n], device=dev),
                "reward": reward_t,
                "done": truncated.clone(),
                "terminated": torch.zeros_like(truncated),
                "truncated": truncated,
            }
        )

    def _set_seed(self, seed: int | None) -> None:
        """Reseed every world's placement generator (world i from SeedSequence(seed) with spawn key i)."""
        base = 0 if seed is None else int(seed)
        for i, w in enumerate(self._worlds):
            w.seed(world_seed(base, i))

    def close(self, *, raise_if_closed: bool = True) -> None:
        for w in getattr(self, "_worlds", ()):
            w.close()
        super().close(raise_if_closed=raise_if_closed)

    # ----------------------------------------------------------------- what the runner reads
    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.robot.joint_names

    @property
    def physics_threads(self) -> int:
        """Worlds step one after the other on the calling thread."""
        return 1

    def bytes_per_world(self) -> int:
        """0: each world is Meta-World's own env, which allocates its physics itself (not sized at start-up)."""
        return 0

    def limit_physics_threads(self, k: int) -> None:
        """Nothing to limit: the worlds step on the calling thread (the batched env's slices of worlds are fixed
        for its life; sharing cores with other processes slows them, it never changes their results)."""
