"""The joint-angle tape: a recorded trajectory the replay streams to the servos (schema version 1).

An uncompressed ``.npz`` (no pickle) holding:

- ``joint_names``: (n,) strings, the tape's column order;
- ``dt``: scalar float, seconds per frame in the recording;
- ``q``: (T, n) float64 joint angles in radians (absolute; play commands q(t) - q(0));
- ``meta``: scalar string of JSON: ``schema_version``, ``kind`` ("selfexp-tape"), ``robot``,
  ``source_checkpoint`` (or null), ``created`` (ISO time), plus free-form extras.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from selfexp.hardware.errors import TapeError
from selfexp.io import load_npz, save_npz

SCHEMA_VERSION = 1
TAPE_KIND = "selfexp-tape"
KEYS = ("joint_names", "dt", "q", "meta")
# largest |angle| (radians, ~16 turns) a tape may hold: anything beyond is a corrupt value, not a pose, and
# converting it to servo counts would overflow (a count of -9223372036854775808 tells a user nothing)
MAX_ABS_ANGLE_RAD = 100.0


def bundled_tape_path() -> Path:
    """The demo tape shipped with selfexp (a smooth quadruped_hw gait, see hardware_replay/make_demo_tape.py)."""
    return Path(str(resources.files("selfexp") / "data" / "demo_tape.npz"))


def now_iso() -> str:
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


@dataclass(frozen=True)
class Tape:
    """A validated tape: a Tape object always has matching shapes, a positive dt and finite angles."""

    joint_names: tuple[str, ...]
    dt: float
    q: np.ndarray
    meta: dict = field(default_factory=dict)
    source: str = "tape"

    def __post_init__(self) -> None:
        src = self.source
        names = tuple(str(j) for j in self.joint_names)
        object.__setattr__(self, "joint_names", names)
        if not names or len(set(names)) != len(names):
            raise TapeError(f"{src}: joint_names must be non-empty and unique (got {list(names)})")
        if not (isinstance(self.dt, int | float) and math.isfinite(self.dt) and self.dt > 0):
            raise TapeError(f"{src}: dt must be a positive number of seconds (got {self.dt!r})")
        q = np.asarray(self.q)
        if not np.issubdtype(q.dtype, np.number) or q.ndim != 2 or q.shape[0] < 1 or q.shape[1] != len(names):
            raise TapeError(
                f"{src}: q must be a numeric (frames x {len(names)}) array for {len(names)} joints "
                f"(got {q.dtype} {q.shape})"
            )
        q = q.astype(np.float64)
        bad = np.argwhere(~np.isfinite(q))
        if len(bad):
            frame, col = bad[0]
            raise TapeError(
                f"{src}: frame {frame}, joint {names[col]}: angle is {q[frame, col]} "
                f"({len(bad)} non-finite values in {len(np.unique(bad[:, 0]))} frames)"
            )
        huge = np.argwhere(np.abs(q) > MAX_ABS_ANGLE_RAD)
        if len(huge):
            frame, col = huge[0]
            raise TapeError(
                f"{src}: frame {frame}, joint {names[col]}: angle {q[frame, col]:g} rad is not a joint angle "
                f"(allowed |q| <= {MAX_ABS_ANGLE_RAD:g} rad; {len(huge)} such values in "
                f"{len(np.unique(huge[:, 0]))} frames)"
            )
        q.setflags(write=False)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "dt", float(self.dt))

    @property
    def num_frames(self) -> int:
        return self.q.shape[0]

    @property
    def duration_s(self) -> float:
        return self.num_frames * self.dt


def make_meta(robot: str, source_checkpoint: str | None = None, **extra) -> dict:
    """Tape metadata with the schema version and creation time filled in."""
    return {
        "schema_version": SCHEMA_VERSION,
        "kind": TAPE_KIND,
        "robot": robot,
        "source_checkpoint": source_checkpoint,
        "created": now_iso(),
        **extra,
    }


def save_tape(path: str | os.PathLike, tape: Tape) -> Path:
    """Write a tape atomically (plain arrays, loadable with allow_pickle=False)."""
    path = Path(path)
    meta = {"schema_version": SCHEMA_VERSION, "kind": TAPE_KIND, **tape.meta}
    save_npz(
        path,
        joint_names=np.array(tape.joint_names, dtype=np.str_),
        dt=np.array(tape.dt, dtype=np.float64),
        q=tape.q,
        meta=np.array(json.dumps(meta)),
    )
    return path


def load_tape(path: str | os.PathLike) -> Tape:
    """Read a tape and validate it: keys, schema version, shapes and finite angles."""
    path = Path(path)
    src = str(path)
    try:
        data = load_npz(path)
    except (FileNotFoundError, ValueError) as exc:
        raise TapeError(str(exc)) from None
    missing = [k for k in KEYS if k not in data]
    if missing:
        raise TapeError(f"{src}: not a tape (missing {', '.join(missing)}; a tape holds {', '.join(KEYS)})")
    try:
        meta = json.loads(str(data["meta"]))
    except json.JSONDecodeError as exc:
        raise TapeError(f"{src}: meta is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise TapeError(f"{src}: meta must be a JSON object")
    if meta.get("schema_version") != SCHEMA_VERSION:
        raise TapeError(
            f"{src}: tape schema version {meta.get('schema_version')!r} is not supported "
            f"(this selfexp reads version {SCHEMA_VERSION})"
        )
    names, dt = data["joint_names"], data["dt"]
    if names.ndim != 1 or names.dtype.kind != "U":
        raise TapeError(
            f"{src}: joint_names must be a 1-D array of strings (got {names.dtype} {names.shape})"
        )
    if dt.shape != () or dt.dtype.kind != "f":
        raise TapeError(f"{src}: dt must be a scalar float (got {dt.dtype} {dt.shape})")
    return Tape(tuple(names.tolist()), float(dt), data["q"], meta, source=src)


def demo_gait(
    joint_names: tuple[str, ...],
    ranges: dict[str, tuple[float, float]],
    *,
    rate_hz: float = 50.0,
    duration_s: float = 3.0,
    frequency_hz: float = 1.0,
    hip_amplitude: float = 0.35,
    ankle_amplitude: float = 0.25,
    fade_s: float = 0.5,
) -> np.ndarray:
    """A smooth trot (T x joints, radians) around the middle of each joint's range.

    Diagonal legs swing together; each ankle lifts a quarter period ahead of its hip. The amplitude
    fades in and out so the tape starts and ends at rest on the mid-range pose.
    """
    t = np.arange(round(duration_s * rate_hz)) / rate_hz
    envelope = np.clip(np.minimum(t, t[-1] - t) / fade_s, 0.0, 1.0)
    envelope = 0.5 - 0.5 * np.cos(np.pi * envelope)
    phase = {"front_left": 0.0, "back_right": 0.0, "front_right": np.pi, "back_left": np.pi}
    q = np.empty((len(t), len(joint_names)))
    for j, name in enumerate(joint_names):
        leg, part = name.rsplit("_", 1)
        lo, hi = ranges[name]
        mid = 0.5 * (lo + hi)
        wave = 2 * np.pi * frequency_hz * t + phase[leg]
        if part == "hip":
            q[:, j] = mid + hip_amplitude * envelope * np.sin(wave)
        else:
            # lift outwards (away from the mid pose, towards the range end farther from zero)
            outward = np.sign(mid) if mid != 0 else 1.0
            q[:, j] = mid + outward * ankle_amplitude * envelope * np.sin(wave + np.pi / 2)
    return q
