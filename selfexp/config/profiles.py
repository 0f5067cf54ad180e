"""The profile group (profile=...): how big and how long a run is."""

from __future__ import annotations

from dataclasses import dataclass

from selfexp.config.checks import require_range


@dataclass
class ProfileConfig:
    """Budgets: how big and how long a run is (demo on a laptop CPU; paper on a GPU machine)."""

    name: str = "demo"
    # curriculum cycles (each runs every behaviour of the curriculum once)
    cycles: int = 2
    # parallel worlds in the batched env
    num_envs: int = 32
    # control steps per episode
    max_episode_steps: int = 1000
    # vector steps collected between update rounds
    steps_per_batch: int = 4
    # SAC updates per vector step (the paper's "updates / env step")
    updates_per_step: float = 1.0
    batch_size: int = 256
    # replay capacity (transitions) of the fresh per-phase buffer
    buffer_size: int = 1_000_000
    # env steps of uniform random actions at the start of every phase
    warmup_steps: int = 10_000
    # length of the deterministic reference episode saved with each checkpoint (0 = episode length)
    reference_steps: int = 0
    # threads for the learner, and the most the physics may use (0 = torch's default: OMP_NUM_THREADS if set,
    # else every core)
    threads: int = 0
    # log training metrics every this many env steps
    log_every: int = 5_000
    # fuse the environment's observation/reward maths with inductor (EnvConfig.compile)
    compile_env: bool = False
    # env steps of one transfer (+experiment=freeze|lesion; fixed, no plateau switching). The demo's 24,576 =
    # 6,144 warm-up + 3 rounds of 32 worlds x 250-step episodes, so both families with 2 seeds fit the 25 min a
    # demo allows (docs/results.md, docs/interventions.md); the paper profile's 5e8 ends the authors' 1e8-5e8 window
    transfer_steps: int = 24_576
    # keep every CPU busy while a phase's env is open (EnvConfig.keep_cores_awake: for machines whose idle CPUs
    # halt and wake up slow; it sped the env, not the demo's update-bound loop, on the 2-vCPU VM of docs/benchmarks.md)
    keep_cores_awake: bool = False

    def __post_init__(self) -> None:
        for name in (
            "cycles",
            "num_envs",
            "max_episode_steps",
            "steps_per_batch",
            "batch_size",
            "buffer_size",
        ):
            if getattr(self, name) < 1:
                raise ValueError(f"profile.{name}={getattr(self, name)}: must be >= 1")
        if self.log_every < 1:
            raise ValueError(f"profile.log_every={self.log_every}: must be >= 1")
        if self.transfer_steps < 1:
            raise ValueError(f"profile.transfer_steps={self.transfer_steps}: must be >= 1")
        for name in ("warmup_steps", "reference_steps", "threads"):
            if getattr(self, name) < 0:
                raise ValueError(f"profile.{name}={getattr(self, name)}: must be >= 0")
        require_range("profile.updates_per_step", self.updates_per_step, low=0)
