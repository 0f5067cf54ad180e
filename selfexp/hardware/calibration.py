"""Servo calibration: which servo drives which joint, and how a joint angle becomes encoder counts.

The file is plain YAML data (read with ``yaml.safe_load``)::

    schema_version: 1
    robot: quadruped_hw
    servos:
      - {joint: front_left_hip, id: 1, neutral: 500, sign: 1, counts_per_rad: 238.7324, min: 270, max: 730}

Per the paper (S11): ``counts = neutral + sign * counts_per_rad * (q(t) - q(0))``; ``neutral`` is the
count at which the servo holds the robot's reference posture, i.e. the tape's first frame.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from selfexp.hardware.errors import CalibrationError
from selfexp.hardware.protocol import MAX_SERVO_ID, POSITION_MAX, POSITION_MIN

SCHEMA_VERSION = 1
SERVO_KEYS = ("joint", "id", "neutral", "sign", "counts_per_rad", "min", "max")
TOP_KEYS = ("schema_version", "robot", "servos")


def bundled_calibration_path() -> Path:
    """The example calibration of the paper's quadruped shipped with selfexp."""
    return Path(str(resources.files("selfexp") / "data" / "quadruped_hw_calibration.yaml"))


@dataclass(frozen=True)
class ServoCalibration:
    """One joint's servo: bus id, neutral count, direction, scale and absolute window (counts)."""

    joint: str
    id: int
    neutral: int
    sign: int
    counts_per_rad: float
    min: int
    max: int

    def __post_init__(self) -> None:
        where = f"joint {self.joint!r} (servo {self.id})"
        if not 0 <= self.id <= MAX_SERVO_ID:
            raise CalibrationError(f"{where}: id must be in 0..{MAX_SERVO_ID}")
        if self.sign not in (1, -1):
            raise CalibrationError(f"{where}: sign must be 1 or -1, not {self.sign}")
        if not (math.isfinite(self.counts_per_rad) and self.counts_per_rad > 0):
            raise CalibrationError(
                f"{where}: counts_per_rad must be a positive number, not {self.counts_per_rad}"
            )
        if not POSITION_MIN <= self.min < self.max <= POSITION_MAX:
            raise CalibrationError(
                f"{where}: window min={self.min} max={self.max} must satisfy "
                f"{POSITION_MIN} <= min < max <= {POSITION_MAX}"
            )
        if not self.min <= self.neutral <= self.max:
            raise CalibrationError(
                f"{where}: neutral {self.neutral} is outside its window [{self.min}, {self.max}]"
            )


@dataclass(frozen=True)
class Calibration:
    """All servos of a robot, in bus order."""

    robot: str
    servos: tuple[ServoCalibration, ...]
    source: str = ""

    def __post_init__(self) -> None:
        if not self.servos:
            raise CalibrationError(f"{self.source or 'calibration'}: no servos")
        for attr in ("joint", "id"):
            seen: set = set()
            for s in self.servos:
                value = getattr(s, attr)
                if value in seen:
                    raise CalibrationError(f"{self.source or 'calibration'}: {attr} {value!r} appears twice")
                seen.add(value)

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(s.joint for s in self.servos)

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(s.id for s in self.servos)

    def servo(self, joint: str) -> ServoCalibration:
        """The servo of a joint."""
        for s in self.servos:
            if s.joint == joint:
                return s
        raise CalibrationError(f"{self.source or 'calibration'}: no servo for joint {joint!r}")

    def column_order(self, joint_names: tuple[str, ...] | list[str]) -> list[int]:
        """Index into ``joint_names`` for each calibrated servo; the joint sets must be equal."""
        missing = [j for j in self.joints if j not in joint_names]
        extra = [j for j in joint_names if j not in self.joints]
        if missing or extra:
            parts = []
            if missing:
                parts.append(f"tape lacks {', '.join(missing)}")
            if extra:
                parts.append(f"calibration has no servo for {', '.join(extra)}")
            raise CalibrationError(
                f"tape joints do not match {self.source or 'the calibration'}: {'; '.join(parts)}"
            )
        return [list(joint_names).index(j) for j in self.joints]

    def to_counts(self, q: np.ndarray, joint_names: tuple[str, ...] | list[str]) -> np.ndarray:
        """Integer counts (T x servos, bus order) for angles q (T x joints, radians), relative to q[0]."""
        q = np.asarray(q, dtype=np.float64)[:, self.column_order(joint_names)]
        dq = q - q[:1]
        neutral = np.array([s.neutral for s in self.servos], dtype=np.float64)
        gain = np.array([s.sign * s.counts_per_rad for s in self.servos], dtype=np.float64)
        return np.rint(neutral + gain * dq).astype(np.int64)

    @property
    def window(self) -> tuple[np.ndarray, np.ndarray]:
        """Absolute (min, max) counts per servo, bus order."""
        return (np.array([s.min for s in self.servos]), np.array([s.max for s in self.servos]))

    def to_dict(self) -> dict:
        return {
            "schema_version": SCHEMA_VERSION,
            "robot": self.robot,
            "servos": [asdict(s) for s in self.servos],
        }


def _servo_from(entry: object, n: int, source: str) -> ServoCalibration:
    where = f"{source}: servos[{n}]"
    if not isinstance(entry, dict):
        raise CalibrationError(f"{where}: expected a mapping with keys {', '.join(SERVO_KEYS)}")
    unknown = sorted(set(entry) - set(SERVO_KEYS))
    missing = [k for k in SERVO_KEYS if k not in entry]
    if unknown:
        raise CalibrationError(f"{where}: unknown key(s) {', '.join(map(str, unknown))}")
    if missing:
        raise CalibrationError(f"{where} ({entry.get('joint', '?')}): missing key(s) {', '.join(missing)}")
    if not isinstance(entry["joint"], str) or not entry["joint"]:
        raise CalibrationError(f"{where}: joint must be a non-empty string")
    values = {}
    for key in ("id", "neutral", "sign", "min", "max"):
        v = entry[key]
        if isinstance(v, bool) or not isinstance(v, int):
            raise CalibrationError(f"{where} ({entry['joint']}): {key} must be an integer, not {v!r}")
        values[key] = v
    cpr = entry["counts_per_rad"]
    if isinstance(cpr, bool) or not isinstance(cpr, int | float):
        raise CalibrationError(f"{where} ({entry['joint']}): counts_per_rad must be a number, not {cpr!r}")
    try:
        return ServoCalibration(joint=entry["joint"], counts_per_rad=float(cpr), **values)
    except CalibrationError as exc:
        raise CalibrationError(f"{source}: {exc}") from None


def load_calibration(path: str | os.PathLike) -> Calibration:
    """Read and validate a calibration YAML file, with an error naming the file and the entry."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"{path}: calibration file not found")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalibrationError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    source = str(path)
    if not isinstance(data, dict):
        raise CalibrationError(f"{source}: expected a mapping with keys {', '.join(TOP_KEYS)}")
    unknown = sorted(set(data) - set(TOP_KEYS))
    if unknown:
        raise CalibrationError(f"{source}: unknown key(s) {', '.join(map(str, unknown))}")
    if data.get("schema_version") != SCHEMA_VERSION:
        raise CalibrationError(
            f"{source}: schema_version {data.get('schema_version')!r} is not supported (expected {SCHEMA_VERSION})"
        )
    if not isinstance(data.get("robot"), str):
        raise CalibrationError(f"{source}: robot must be a robot name such as quadruped_hw")
    servos = data.get("servos")
    if not isinstance(servos, list):
        raise CalibrationError(f"{source}: servos must be a list with one entry per joint")
    return Calibration(
        robot=data["robot"],
        servos=tuple(_servo_from(e, n, source) for n, e in enumerate(servos)),
        source=source,
    )
