"""Shared helpers of the hardware replay tests (plain functions, not fixtures, so conftest.py stays untouched)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from selfexp.hardware.calibration import Calibration, ServoCalibration
from selfexp.hardware.tape import Tape, make_meta, save_tape

JOINTS = ("a_hip", "b_hip", "c_ankle")
CPR = 238.7324


def calibration(window: int = 200, neutral: int = 500) -> Calibration:
    """Three servos (ids 1, 2, 3; the middle one mounted mirrored) with a +-window around neutral."""
    return Calibration(
        "test_robot",
        tuple(
            ServoCalibration(j, i + 1, neutral, -1 if i == 1 else 1, CPR, neutral - window, neutral + window)
            for i, j in enumerate(JOINTS)
        ),
    )


def write_calibration(path: Path, cal: Calibration | None = None) -> Path:
    path.write_text(yaml.safe_dump((cal or calibration()).to_dict(), sort_keys=False))
    return path


def sine_tape(frames: int = 40, amplitude: float = 0.3, dt: float = 0.02, joints=JOINTS) -> Tape:
    """A smooth tape starting at rest: q0 offset per joint plus a slow sine."""
    t = np.arange(frames) * dt
    q = np.stack(
        [
            0.1 * k + amplitude * np.sin(2 * np.pi * 1.0 * t + k) - amplitude * np.sin(k)
            for k in range(len(joints))
        ],
        axis=1,
    )
    return Tape(tuple(joints), dt, q, make_meta("test_robot"))


def write_tape(path: Path, tape: Tape | None = None) -> Path:
    return save_tape(path, tape or sine_tape())


def expected_counts(tape: Tape, cal: Calibration) -> np.ndarray:
    """counts = neutral + sign * counts_per_rad * (q - q0), computed independently of the library."""
    cols = [tape.joint_names.index(s.joint) for s in cal.servos]
    q = tape.q[:, cols]
    sign = np.array([s.sign for s in cal.servos])
    cpr = np.array([s.counts_per_rad for s in cal.servos])
    neutral = np.array([s.neutral for s in cal.servos])
    return np.rint(neutral + sign * cpr * (q - q[0])).astype(int)


# a short walk run trained with settings that differ from the robot's, behaviour's and profile's defaults
ODD_SETTINGS = {
    "profile.max_episode_steps": 30,
    "profile.reference_steps": 30,
    "behaviors.walk.weights.alive": 0.25,
    "robot.reset_noise_scale": 0.05,
}


def train_odd_run(root: Path) -> Path:
    """Train `ODD_SETTINGS` (smoke profile, walk only, one cycle: about 15 s) and return the run directory."""
    from tests.conftest import run_app

    run = root / "run"
    overrides = [f"{k}={v}" for k, v in ODD_SETTINGS.items()]
    run_app(
        "launch/train.py",
        "profile=smoke",
        "logger=none",
        "curriculum=walk_only",
        "profile.cycles=1",
        *overrides,
        f"hydra.run.dir={run}",
        cwd=root,
    )
    return run
