"""Typed schema of the replay app (`conf/replay.yaml`), registered in Hydra's ConfigStore as `replay_schema`.

Library code receives these dataclasses (via ``OmegaConf.to_object``), never a DictConfig. Every numeric
key is checked in ``__post_init__`` (range and sign), so a bad value is refused with one line naming the key
before a file is written or a port opened.
"""

from __future__ import annotations

import enum
import math
import typing
from dataclasses import dataclass, field, is_dataclass

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

# servo positions and move times the bus protocol can carry (selfexp.hardware.protocol)
POSITION_MAX = 1000
MOVE_TIME_MAX_MS = 30000


def _require(key: str, value: object, ok: bool, allowed: str) -> None:
    """A one-line error naming the key, the bad value and what is allowed."""
    if not ok:
        raise ValueError(f"{key}={value!r}: must be {allowed}")


def _require_int(key: str, value: int, lo: int, hi: int | None = None) -> None:
    if hi is None:
        _require(key, value, value >= lo, f">= {lo}")
    else:
        _require(key, value, lo <= value <= hi, f"in {lo}..{hi}")


def _require_positive(key: str, value: float, hi: float = math.inf, unit: str = "") -> None:
    """0 < value <= hi (and finite): NaN and inf fail too."""
    allowed = "> 0" if hi == math.inf else f"> 0 and <= {hi:g}"
    _require(key, value, math.isfinite(value) and 0 < value <= hi, allowed + (f" ({unit})" if unit else ""))


class Mode(enum.Enum):
    """What the app does: stream a tape to the servos, or record one from a checkpoint in simulation."""

    play = "play"
    record = "record"


class OnViolation(enum.Enum):
    """What pre-flight does when a frame breaks a limit: refuse to play, or clamp and report."""

    refuse = "refuse"
    clamp = "clamp"


@dataclass
class BusConfig:
    """Reply handling on the servo bus."""

    # seconds to wait for a servo's reply before retrying
    timeout_s: float = 0.05
    # how many times a read is re-sent before the servo counts as failed
    retries: int = 1

    def __post_init__(self) -> None:
        _require_positive("bus.timeout_s", self.timeout_s, 10.0, "seconds")
        _require_int("bus.retries", self.retries, 0, 100)


@dataclass
class FeedbackConfig:
    """Position feedback while streaming."""

    # with wait_feedback: every servo within this many counts of its command before the next frame
    tolerance_counts: int = 15
    # with wait_feedback: give up waiting after this long and go on (counted in the summary)
    timeout_s: float = 0.25
    # without wait_feedback: read all positions every this many frames for the tracking error (0 = never)
    monitor_every: int = 10

    def __post_init__(self) -> None:
        _require_int("feedback.tolerance_counts", self.tolerance_counts, 0, POSITION_MAX)
        _require_positive("feedback.timeout_s", self.timeout_s, 60.0, "seconds")
        _require_int("feedback.monitor_every", self.monitor_every, 0)


@dataclass
class SafetyConfig:
    """Limits checked before and during play; there is no switch that turns them off."""

    # largest change of one servo's command from one frame to the next (counts; 40 = 9.6 degrees)
    max_step_counts: int = 40
    # a frame outside a window or step bound: refuse to play, or clamp it and report how many frames changed
    on_violation: OnViolation = OnViolation.refuse
    # refuse to start when a servo's supply voltage is lower (V)
    min_voltage_v: float = 6.0
    # refuse to start when a servo is hotter (degrees C)
    max_temperature_c: int = 70

    def __post_init__(self) -> None:
        _require_int("safety.max_step_counts", self.max_step_counts, 1, POSITION_MAX)
        v = self.min_voltage_v
        _require("safety.min_voltage_v", v, math.isfinite(v) and 0 <= v <= 30, "in 0..30 (volts)")
        _require_int("safety.max_temperature_c", self.max_temperature_c, 0, 100)


@dataclass
class SimConfig:
    """The simulated servo chain used when `port` is empty."""

    # virtual servos start within +- this many counts of neutral, so the ramp has work to do
    start_offset_counts: int = 20
    # seed of those start offsets
    seed: int = 0

    def __post_init__(self) -> None:
        _require_int("sim.start_offset_counts", self.start_offset_counts, 0, POSITION_MAX)
        _require_int("sim.seed", self.seed, 0)


@dataclass
class RecordConfig:
    """mode=record: which checkpoint to roll out, and for how long."""

    # a run directory (then `phase` picks the checkpoint) or one checkpoint folder
    source: str = ""
    # in a run directory: "last", a phase index (e.g. 3) or a checkpoint folder name (p003_c01_walk_a0)
    phase: str = "last"
    # control steps of the deterministic rollout (the tape's frames)
    steps: int = 1000
    # seed of the rollout's initial state
    seed: int = 0
    # the hardware robot whose joint ranges the recorded angles are checked against
    hardware_robot: str = "quadruped_hw"

    def __post_init__(self) -> None:
        _require_int("record.steps", self.steps, 1)
        _require_int("record.seed", self.seed, 0)


@dataclass
class ReplayAppConfig:
    """hardware_replay/play.py: record a joint-angle tape in simulation, or stream one to bus servos."""

    mode: Mode = Mode.play
    # play: the tape to stream (empty = the bundled demo tape); record: where to write (empty = <run>/tapes/)
    tape: str = ""
    # servo calibration YAML (empty = the bundled example for quadruped_hw); record checks the tape against it
    calibration: str = ""
    # serial device (/dev/ttyUSB0, a pty) or pyserial URL; empty = the simulated servo chain
    port: str = ""
    baud: int = 115200
    # frames per second sent to the servos (null = the tape's own rate, 1/dt)
    rate_hz: float | None = None
    # move time written with each frame (null = one frame period)
    move_time_ms: int | None = None
    # start every frame's moves together (N wait-writes + one broadcast MOVE_START) instead of one by one
    sync: bool = True
    # read positions after each frame and wait until every servo is within tolerance (or a timeout)
    wait_feedback: bool = False
    # seconds of the slow ramp from the servos' read positions to the first frame
    ramp_s: float = 1.0
    # print the live status line
    live: bool = True
    bus: BusConfig = field(default_factory=BusConfig)
    feedback: FeedbackConfig = field(default_factory=FeedbackConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    record: RecordConfig = field(default_factory=RecordConfig)

    def __post_init__(self) -> None:
        _require_int("baud", self.baud, 1)
        if self.rate_hz is not None:
            _require_positive(
                "rate_hz", self.rate_hz, 1000.0, "frames per second, or null for the tape's rate"
            )
        if self.move_time_ms is not None:
            _require_int("move_time_ms", self.move_time_ms, 0, MOVE_TIME_MAX_MS)
        r = self.ramp_s
        _require("ramp_s", r, math.isfinite(r) and 0 <= r <= 60, "in 0..60 (seconds)")


def unknown_keys(cfg: DictConfig, schema: type, prefix: str = "") -> list[str]:
    """Keys of a composed config that its dataclass schema does not define (added with Hydra's `+`)."""
    types = typing.get_type_hints(schema)
    out = []
    for key in cfg.keys():
        name = f"{prefix}{key}"
        if key not in types:
            out.append(name)
        elif is_dataclass(types[key]) and isinstance(cfg[key], DictConfig):
            out += unknown_keys(cfg[key], types[key], f"{name}.")
    return out


def register_configs() -> None:
    """Register the replay schema with Hydra's ConfigStore (idempotent)."""
    ConfigStore.instance().store(name="replay_schema", node=ReplayAppConfig)


register_configs()
