"""Settings of the legged robots' batched env (the `robot` config group sets the robot's own), and which of make_env's
options set them or the behaviour."""

from __future__ import annotations

from dataclasses import dataclass, fields

from selfexp.envs import rewards as R
from selfexp.robot_kinds import TRAINABLE_ROBOTS, check_backend
from selfexp.robots import CONES


@dataclass
class EnvConfig:
    """Settings of the batched environment (the `robot` config group sets the robot's own)."""

    robot: str = "quadruped"
    num_envs: int = 1
    # control steps per episode; episodes end on this time limit, reported as `truncated`
    max_episode_steps: int = 1000
    # physics steps per control step (1/120 s each: 60 Hz control)
    substeps: int = 2
    # end an episode with `terminated` when the torso falls below the robot's fall height
    terminate_on_fall: bool = False
    # uniform noise on joint angles (rad) and Gaussian noise on velocities at reset
    reset_noise_scale: float = 0.1
    # the walk target is this far along +x (m)
    target_distance: float = 1000.0
    # MuJoCo threads (0: automatic, at most torch's intra-op thread count, which follows OMP_NUM_THREADS, the CPU
    # affinity mask and profile.threads, so parallel sweep jobs and cluster allocations share the cores they are
    # given; and no more than there is physics for, see below)
    nthread: int = 0
    # with nthread=0, each thread needs this much single-threaded physics per control step (milliseconds, timed
    # at construction): handing worlds to MuJoCo's pool costs time every step, and below this the calling thread
    # alone is faster. None: 0.75, or 0.2 with keep_cores_awake, both measured on the 2-vCPU VM of
    # benchmarks/env_throughput.py, where a second thread pays from ~1.5 ms (the quadruped from ~96 worlds, the
    # hexapod from ~48), and from ~0.4 ms with the cores kept awake; 0 always uses them all
    min_physics_ms_per_thread: float | None = None
    # while the env is open, keep every CPU of the process busy when otherwise idle (one SCHED_IDLE spinning
    # thread per CPU, selfexp.envs.awake), for machines whose idle CPUs halt and wake up slow, as on the VM
    # above, where it made 64 quadruped worlds 25-40 % faster (on two threads); the CPUs then show as fully busy.
    # Linux only
    keep_cores_awake: bool = False
    # torch device for observations and rewards (physics stays on the CPU)
    device: str = "cpu"
    # another MJCF file for the robot (same joints and actuators as its constants module)
    xml_path: str | None = None
    # friction cone set at load (selfexp.robots.CONES); None = the model file's (pyramidal for the bundled robots)
    cone: str | None = None
    # fuse observation and reward maths with inductor (~16 s for the first env in a process from an empty
    # inductor cache, ~5 s from a warm one, 1-2 s for each further env; ~5x less overhead than eager)
    compile: bool = False
    # physics engine (selfexp.robot_kinds.LEGGED.backends): `mujoco`, MuJoCo C through mujoco.rollout on CPU
    # threads (float64); `mjx`, MuJoCo XLA on jax's device for `device` (float32, the GPU's where there is one; the
    # `gpu` extra, selfexp.envs.mjx_backend, docs/gpu.md). Observations, rewards and resets are the same torch
    # functions
    backend: str = "mujoco"

    def __post_init__(self) -> None:
        if self.robot not in TRAINABLE_ROBOTS:
            raise ValueError(f"unknown robot {self.robot!r}; choose one of {', '.join(TRAINABLE_ROBOTS)}")
        for name in ("num_envs", "max_episode_steps", "substeps"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.nthread < 0:
            raise ValueError(f"nthread must be >= 0, got {self.nthread}")
        if self.cone is not None and self.cone not in CONES:
            raise ValueError(f"cone={self.cone!r}: choose one of {', '.join(CONES)}")
        check_backend("backend", self.backend)
        if self.min_physics_ms_per_thread is None:
            self.min_physics_ms_per_thread = 0.2 if self.keep_cores_awake else 0.75
        if not self.min_physics_ms_per_thread >= 0:
            raise ValueError(f"min_physics_ms_per_thread must be >= 0, got {self.min_physics_ms_per_thread}")


ENV_KEYS = {f.name for f in fields(EnvConfig)} - {"robot", "num_envs"}
BEHAVIOR_KEYS = {f.name for f in fields(R.BehaviorConfig)} - {"name"}
