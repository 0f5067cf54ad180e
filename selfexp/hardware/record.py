"""mode=record: a checkpoint's deterministic rollout in simulation, written as a joint-angle tape.

The tape holds the recorded robot's absolute joint angles (radians, from the env's `joint_pos`, not the
normalised observation the authors' tape held). They are checked against the hardware robot's joint
ranges, and every joint that leaves them is reported with the amount.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import robot_assets
from selfexp import rundir
from selfexp.hardware.config import RecordConfig
from selfexp.hardware.errors import RecordError
from selfexp.hardware.tape import Tape, make_meta, save_tape

# (checkpoint, manifest, steps, seed) -> (rollout arrays, seconds per step)
Rollout = Callable[[rundir.Checkpoint, dict, int, int], tuple[dict[str, np.ndarray], float]]


@dataclass(frozen=True)
class RangeExcursion:
    """A joint whose recorded angles leave the hardware robot's range."""

    joint: str
    low: float
    high: float
    seen_min: float
    seen_max: float
    frames: int

    @property
    def by(self) -> float:
        """The largest distance outside the range (radians)."""
        return max(self.low - self.seen_min, self.seen_max - self.high, 0.0)

    def __str__(self) -> str:
        return (
            f"{self.joint}: recorded {math.degrees(self.seen_min):.1f}..{math.degrees(self.seen_max):.1f} deg "
            f"leaves the range {math.degrees(self.low):.1f}..{math.degrees(self.high):.1f} deg "
            f"by {math.degrees(self.by):.1f} deg ({self.frames} frames)"
        )


def find_checkpoint(source: str | os.PathLike, phase: str = "last") -> tuple[rundir.Checkpoint, dict]:
    """The checkpoint named by a run directory plus a phase selector, or by a checkpoint folder."""
    path = Path(source)
    if not str(source):
        raise RecordError("mode=record needs record.source=<run directory or checkpoint folder>")
    try:
        if rundir.is_run_dir(path):
            run = path
        elif (path / rundir.ACTOR_FILE).is_file() and rundir.is_run_dir(path.parent.parent):
            run, phase = path.parent.parent, path.name
        else:
            raise RecordError(f"{path}: neither a run directory nor a checkpoint folder of one")
        manifest = rundir.read_manifest(run)
        accepted = rundir.checkpoints(run)
        every = rundir.checkpoints(run, status=None)
    except rundir.RunDirError as exc:
        raise RecordError(str(exc)) from None
    phase = str(phase)
    if phase == "last":
        if not accepted:
            raise RecordError(f"{run}: no successful checkpoint yet")
        return accepted[-1], manifest
    if phase.isdigit():
        found = [c for c in accepted if c.index == int(phase)] or [c for c in every if c.index == int(phase)]
    else:
        found = [c for c in every if c.name == phase]
    if not found:
        names = ", ".join(c.name for c in every) or "none"
        raise RecordError(f"{run}: no checkpoint {phase!r} (phases: {names})")
    return found[-1], manifest


def simulate(checkpoint: rundir.Checkpoint, manifest: dict, steps: int, seed: int) -> tuple[dict, float]:
    """The checkpoint's deterministic rollout in its own robot and behaviour (selfexp.envs)."""
    from selfexp.envs import deterministic_rollout, make_env

    policy = rundir.load_actor(checkpoint.path, manifest)
    env = make_env(manifest["robot"]["name"], checkpoint.behavior, num_envs=1, seed=seed)
    try:
        data = deterministic_rollout(env, policy, steps, seed)
        return data, float(env.control_dt)
    finally:
        env.close()


def tape_from_rollout(
    data: dict[str, np.ndarray], dt: float, joint_names: tuple[str, ...], meta: dict
) -> tuple[Tape, int | None]:
    """A tape of the rollout's joint angles, cut after the first episode end (a reset would be a jump)."""
    q = np.asarray(data["joint_pos"], dtype=np.float64)
    if q.ndim == 3 and q.shape[1] == 1:
        q = q[:, 0]
    if q.ndim != 2 or q.shape[1] != len(joint_names):
        raise RecordError(f"rollout joint_pos has shape {q.shape}, expected (steps, {len(joint_names)})")
    cut = None
    dones = np.asarray(data.get("dones", np.zeros(len(q), bool))).reshape(len(q), -1).any(axis=1)
    if dones[:-1].any():
        cut = int(np.flatnonzero(dones)[0]) + 1
        q = q[:cut]
    return Tape(joint_names, dt, q, meta, source="rollout"), cut


def range_excursions(tape: Tape, hardware_robot: str) -> list[RangeExcursion]:
    """Joints whose recorded absolute angles leave the hardware robot's JOINT_RANGES."""
    ranges = robot_assets.constants(hardware_robot).JOINT_RANGES
    out = []
    for j, name in enumerate(tape.joint_names):
        lo, hi = ranges[name]
        col = tape.q[:, j]
        n = int(((col < lo) | (col > hi)).sum())
        if n:
            out.append(RangeExcursion(name, lo, hi, float(col.min()), float(col.max()), n))
    return out


def default_tape_path(checkpoint: rundir.Checkpoint) -> Path:
    """Where a recorded tape goes unless `tape=` says otherwise: the run directory's tapes/ folder."""
    return checkpoint.run / "tapes" / f"{checkpoint.name}.npz"


def record(
    cfg: RecordConfig, out: str = "", *, rollout: Rollout = simulate, log=print
) -> tuple[Path, Tape, list[RangeExcursion]]:
    """Roll out a checkpoint, write its tape and report joints outside the hardware robot's ranges."""
    checkpoint, manifest = find_checkpoint(cfg.source, cfg.phase)
    joint_names = tuple(manifest["robot"]["joint_names"])
    hw_joints = robot_assets.constants(cfg.hardware_robot).JOINT_NAMES
    missing = [j for j in joint_names if j not in hw_joints]
    if missing:
        raise RecordError(
            f"{checkpoint.path}: robot {manifest['robot']['name']!r} has joints with no counterpart on "
            f"{cfg.hardware_robot}: {', '.join(missing)}"
        )
    log(
        f"recording {checkpoint.path} ({checkpoint.behavior}, cycle {checkpoint.cycle}): {cfg.steps} steps, seed {cfg.seed}"
    )
    data, dt = rollout(checkpoint, manifest, cfg.steps, cfg.seed)
    meta = make_meta(
        manifest["robot"]["name"],
        str(checkpoint.path.resolve()),
        hardware_robot=cfg.hardware_robot,
        behavior=checkpoint.behavior,
        cycle=checkpoint.cycle,
        phase_index=checkpoint.index,
        steps=cfg.steps,
        seed=cfg.seed,
    )
    tape, cut = tape_from_rollout(data, dt, joint_names, meta)
    if cut is not None:
        log(f"the episode ended at step {cut}: the tape keeps its first {cut} frames")
    excursions = range_excursions(tape, cfg.hardware_robot)
    tape.meta["range_excursions"] = [str(e) for e in excursions]
    path = save_tape(Path(out) if out else default_tape_path(checkpoint), tape)
    log(
        f"wrote {path}: {tape.num_frames} frames x {len(joint_names)} joints, dt {dt:.4f} s ({tape.duration_s:.1f} s)"
    )
    if excursions:
        log(f"{len(excursions)} joints leave {cfg.hardware_robot}'s ranges:")
        for e in excursions:
            log(f"  {e}")
    else:
        log(f"every joint stays inside {cfg.hardware_robot}'s ranges")
    return path, tape, excursions
