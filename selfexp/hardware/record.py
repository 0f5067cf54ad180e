"""mode=record: a checkpoint's deterministic rollout in simulation, written as a joint-angle tape.

The rollout runs in the env the run was trained in: robot model, episode length, reset noise and the
behaviour's reward weights come from the run's saved training config (`rundir.read_train_config`), not
from today's defaults. The tape holds the recorded robot's absolute joint angles (radians, from the env's
`joint_pos`, not the normalised observation the authors' tape held). They are checked against the hardware
robot's joint ranges, and then exactly as play will check them: converted to counts with the calibration
the tape will be played with, against its windows and the step bound.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import robot_assets
from selfexp import rundir, runlock
from selfexp.envs.rewards import BehaviorConfig
from selfexp.hardware.calibration import Calibration, bundled_calibration_path, load_calibration
from selfexp.hardware.config import RecordConfig, SafetyConfig
from selfexp.hardware.errors import RecordError
from selfexp.hardware.replay import plan
from selfexp.hardware.safety import PreflightReport
from selfexp.hardware.tape import Tape, make_meta, save_tape
from selfexp.io import DiskFull


@dataclass(frozen=True)
class RolloutEnv:
    """The env a checkpoint is rolled out in: its behaviour and make_env's options, as the run was trained."""

    behavior: BehaviorConfig | str
    options: dict
    # where the settings came from, for the log
    source: str

    def describe(self) -> dict:
        """The settings as plain data, for the tape's meta."""
        beh = self.behavior if isinstance(self.behavior, str) else dataclasses.asdict(self.behavior)
        return {"behavior": beh, **self.options, "source": self.source}


# (checkpoint, manifest, steps, seed, env) -> (rollout arrays, seconds per step)
Rollout = Callable[[rundir.Checkpoint, dict, int, int, RolloutEnv], tuple[dict[str, np.ndarray], float]]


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


def find_checkpoint(
    source: str | os.PathLike, phase: str = "last"
) -> tuple[rundir.Checkpoint, rundir.RunManifest]:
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
        manifest = rundir.read_run(run)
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


def rollout_env(checkpoint: rundir.Checkpoint, manifest: rundir.RunManifest) -> RolloutEnv:
    """The env the checkpoint was trained in, read from the run's saved training config.

    A run without a saved config (written by hand, or by a selfexp before configs were saved) falls back to
    the robot's and behaviour's defaults, and says so."""
    from omegaconf import OmegaConf

    from selfexp.config import TrainConfig
    from selfexp.training.env import env_options

    run = checkpoint.run
    try:
        saved = rundir.read_train_config(run)
    except rundir.RunDirError as exc:
        raise RecordError(str(exc)) from None
    if not saved:
        return RolloutEnv(checkpoint.behavior, {}, "defaults (the run has no saved training config)")
    path = rundir.train_config_path(run)
    # the rollout runs on the CPU whatever device the run trained on
    saved = {**saved, "device": "cpu"}
    try:
        tc = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(TrainConfig), saved))
    except Exception as exc:  # omegaconf's errors, or a schema's ValueError wrapped in one
        raise RecordError(
            f"{path}: the run's saved training config does not fit this selfexp ({str(exc).strip().splitlines()[0]})"
        ) from None
    if tc.robot.name != manifest.robot["name"]:
        raise RecordError(
            f"{path}: trained robot {tc.robot.name!r} differs from the manifest's {manifest.robot['name']!r}"
        )
    if checkpoint.behavior not in tc.behaviors:
        raise RecordError(f"{path}: no config for behaviour {checkpoint.behavior!r} of {checkpoint.name}")
    return RolloutEnv(tc.behaviors[checkpoint.behavior], env_options(tc), str(path))


def simulate(
    checkpoint: rundir.Checkpoint,
    manifest: rundir.RunManifest,
    steps: int,
    seed: int,
    env_settings: RolloutEnv,
) -> tuple[dict, float]:
    """The checkpoint's deterministic rollout in the env it was trained in (selfexp.envs)."""
    from selfexp.envs import deterministic_rollout, make_env

    policy = rundir.load_actor(checkpoint.path, manifest)
    env = make_env(
        manifest.robot["name"], env_settings.behavior, num_envs=1, seed=seed, **env_settings.options
    )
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


def writable_or_error(path: Path, default: bool) -> None:
    """Refuse, before any work, a tape path in a folder that cannot be written (a read-only run directory)."""
    if path.is_dir():
        raise RecordError(f"tape={path}: is a folder; give a file name such as {path / 'tape.npz'}")
    folder = path.parent
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    if not os.access(folder, os.W_OK | os.X_OK):
        hint = "; pass tape=<path> to write it elsewhere" if default else ""
        raise RecordError(f"{path}: cannot write the tape, {folder} is not writable{hint}")


def record(
    cfg: RecordConfig,
    out: str = "",
    *,
    calibration: str = "",
    safety: SafetyConfig | None = None,
    rollout: Rollout = simulate,
    log=print,
) -> tuple[Path, Tape, list[RangeExcursion], PreflightReport]:
    """Roll out a checkpoint, write its tape, and check it as play will (calibration windows, step bound).

    `calibration` and `safety` are the ones the tape will be played with (empty: play's default calibration).
    Everything that can refuse the job (the source, its joints, the calibration, the tape's folder) is checked
    before the rollout.
    """
    safety = safety or SafetyConfig()
    checkpoint, manifest = find_checkpoint(cfg.source, cfg.phase)
    joint_names = hardware_joints(checkpoint, manifest, cfg.hardware_robot, log)
    cal: Calibration = load_calibration(calibration or bundled_calibration_path())
    cal.column_order(joint_names)  # the tape's joints must be the calibration's, as play requires
    path = Path(out) if out else default_tape_path(checkpoint)
    writable_or_error(path, default=not out)
    tape, excursions, report = recorded_tape(cfg, checkpoint, manifest, cal, safety, rollout, log)
    write_tape(path, tape)
    log_checks(path, tape, excursions, report, cfg.hardware_robot, cal, calibration, log)
    return path, tape, excursions, report


def hardware_joints(
    checkpoint: rundir.Checkpoint, manifest: rundir.RunManifest, hardware_robot: str, log
) -> tuple[str, ...]:
    """The recorded robot's joints (the tape's columns), refused unless the hardware robot has every one; says
    when the run is still being trained (its finished checkpoints are recorded)."""
    writer = runlock.active_writer(checkpoint.run)
    if writer:
        log(
            f"{checkpoint.run} is still being written ({writer}); recording {checkpoint.name}, finished so far"
        )
    joint_names = tuple(manifest.robot["joint_names"])
    hw_joints = robot_assets.constants(hardware_robot).JOINT_NAMES
    missing = [j for j in joint_names if j not in hw_joints]
    if missing:
        raise RecordError(
            f"{checkpoint.path}: robot {manifest.robot['name']!r} has joints with no counterpart on "
            f"{hardware_robot}: {', '.join(missing)}"
        )
    return joint_names


def recorded_tape(
    cfg: RecordConfig,
    checkpoint: rundir.Checkpoint,
    manifest: rundir.RunManifest,
    cal: Calibration,
    safety: SafetyConfig,
    rollout: Rollout,
    log,
) -> tuple[Tape, list[RangeExcursion], PreflightReport]:
    """The checkpoint's rollout in the env it was trained in, as a tape whose meta records the hardware range
    excursions and play's pre-flight check with `cal` and `safety`."""
    env_settings = rollout_env(checkpoint, manifest)
    log(
        f"recording {checkpoint.path} ({checkpoint.behavior}, cycle {checkpoint.cycle}): {cfg.steps} steps, "
        f"seed {cfg.seed}; env settings from {env_settings.source}"
    )
    data, dt = rollout(checkpoint, manifest, cfg.steps, cfg.seed, env_settings)
    meta = make_meta(
        manifest.robot["name"],
        str(checkpoint.path.resolve()),
        hardware_robot=cfg.hardware_robot,
        behavior=checkpoint.behavior,
        cycle=checkpoint.cycle,
        phase_index=checkpoint.index,
        steps=cfg.steps,
        seed=cfg.seed,
        env=env_settings.describe(),
    )
    tape, cut = tape_from_rollout(data, dt, tuple(manifest.robot["joint_names"]), meta)
    if cut is not None:
        log(f"the episode ended at step {cut}: the tape keeps its first {cut} frames")
    excursions = range_excursions(tape, cfg.hardware_robot)
    tape.meta["range_excursions"] = [str(e) for e in excursions]
    _, report = plan(tape, cal, safety)
    tape.meta["calibration"] = cal.source
    tape.meta["preflight"] = report.lines()
    return tape, excursions, report


def write_tape(path: Path, tape: Tape) -> None:
    """Save the tape (atomically, tape.save_tape); a full disk or an unwritable path is one RecordError line."""
    try:
        save_tape(path, tape)
    except DiskFull as exc:
        raise RecordError(f"{exc}; no tape was written: free some space and rerun the same command") from None
    except OSError as exc:
        raise RecordError(f"{path}: cannot write the tape ({exc.strerror or exc})") from None


def log_checks(
    path: Path,
    tape: Tape,
    excursions: list[RangeExcursion],
    report: PreflightReport,
    hardware_robot: str,
    cal: Calibration,
    calibration: str,
    log,
) -> None:
    """Say what was written, which joints leave the hardware's ranges, and whether play would play it."""
    log(
        f"wrote {path}: {tape.num_frames} frames x {len(tape.joint_names)} joints, dt {tape.dt:.4f} s "
        f"({tape.duration_s:.1f} s)"
    )
    if excursions:
        log(f"{len(excursions)} joints leave {hardware_robot}'s ranges:")
        for e in excursions:
            log(f"  {e}")
    else:
        log(f"every joint stays inside {hardware_robot}'s ranges")
    for line in report.lines():
        log(f"  {line}")
    if report.ok:
        log(f"play check: every frame inside the windows of {cal.source} and the step bound")
        log(
            f"play it with: python hardware_replay/play.py tape={path}"
            + (f" calibration={calibration}" if calibration else "")
        )
    elif report.clamped_frames:
        log(
            f"play check: play with safety.on_violation=clamp clamps {report.clamped_frames} frames (listed above)"
        )
    else:
        log(
            f"play check: play with {cal.source} would refuse this tape: {len(report.violations)} limit "
            "violation(s) (listed above); record another checkpoint, use another calibration, or play with "
            "safety.on_violation=clamp"
        )
