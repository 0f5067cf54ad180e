"""Streaming a tape to the servos: plan, pre-start checks, slow ramp, paced frames, torque off in `finally`.

SIGINT and SIGTERM only ask for a stop (`DeferredStop`), checked between frames, so no signal can cut the
final torque off short.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from selfexp.hardware.bus import ServoBus
from selfexp.hardware.calibration import Calibration
from selfexp.hardware.config import FeedbackConfig, SafetyConfig
from selfexp.hardware.errors import BusError, HardwareError, SafetyError
from selfexp.hardware.safety import PreflightReport, SafetyGuard, preflight
from selfexp.hardware.stopping import DeferredStop
from selfexp.hardware.tape import Tape


@dataclass
class StreamOptions:
    """How frames are paced and confirmed."""

    rate_hz: float
    move_time_ms: int
    sync: bool = True
    wait_feedback: bool = False
    ramp_s: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be > 0 (got {self.rate_hz})")
        if not 0 <= self.move_time_ms <= 30000:
            raise ValueError(f"move_time_ms must be in 0..30000 (got {self.move_time_ms})")


@dataclass
class ReplayResult:
    """What happened: whether the whole tape was played, and the figures of the summary."""

    completed: bool = False
    total_frames: int = 0
    frames_sent: int = 0
    ramp_frames: int = 0
    # frames written to the bus, ramp included (0 means nothing moved)
    commands_sent: int = 0
    rate_hz: float = 0.0
    seconds: float = 0.0
    worst_error_counts: int | None = None
    worst_error_servo: int | None = None
    feedback_timeouts: int = 0
    clamped_frames: int = 0
    torque_off: bool = False
    reason: str = ""


def plan(tape: Tape, calibration: Calibration, safety: SafetyConfig) -> tuple[np.ndarray, PreflightReport]:
    """The counts to play (frames x servos, bus order) and the pre-flight report; nothing is sent."""
    counts = calibration.to_counts(tape.q, tape.joint_names)
    return preflight(counts, calibration, safety.max_step_counts, safety.on_violation.value)


def ramp(start: np.ndarray, first: np.ndarray, rate_hz: float, ramp_s: float, max_step: int) -> np.ndarray:
    """Frames from the read positions towards the first tape frame (exclusive), each step within max_step."""
    distance = int(np.max(np.abs(first - start))) if len(start) else 0
    n = max(1, math.ceil(ramp_s * rate_hz), math.ceil(distance / max_step))
    k = np.arange(1, n)[:, None] / n
    return np.rint(start[None, :] + (first - start)[None, :] * k).astype(np.int64)


class LiveLine:
    """One status line: redrawn in place on a terminal, a plain line every second otherwise."""

    def __init__(self, stream: TextIO | None = None, enabled: bool = True):
        self.stream = stream or sys.stdout
        self.enabled = enabled
        self.tty = self.stream.isatty()
        self._last = 0.0

    def update(self, text: str, final: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not final and now - self._last < (0.1 if self.tty else 1.0):
            return
        self._last = now
        if self.tty:
            self.stream.write("\r\033[K" + text + ("\n" if final else ""))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def check_servos(bus: ServoBus, calibration: Calibration, safety: SafetyConfig, log) -> dict[int, int]:
    """Read every servo's position, voltage and temperature; refuse to start outside the limits."""
    positions = {}
    for s in calibration.servos:
        pos = bus.read_position(s.id)
        vin = bus.read_voltage(s.id)
        temp = bus.read_temperature(s.id)
        log(
            f"servo {s.id:3d} {s.joint:<18s} at {pos:4d} counts  {vin:5.2f} V  {temp:3d} C  window [{s.min}, {s.max}]"
        )
        if not s.min <= pos <= s.max:
            raise SafetyError(
                f"servo {s.id} ({s.joint}) reads {pos}, outside its window [{s.min}, {s.max}]: "
                "move it into the window by hand (torque is off) and start again"
            )
        if vin < safety.min_voltage_v:
            raise SafetyError(
                f"servo {s.id} ({s.joint}): {vin:.2f} V is below safety.min_voltage_v={safety.min_voltage_v}"
            )
        if temp > safety.max_temperature_c:
            raise SafetyError(
                f"servo {s.id} ({s.joint}): {temp} C is above safety.max_temperature_c={safety.max_temperature_c}"
            )
        positions[s.id] = pos
    return positions


class _Player:
    """One playback's steps on the bus: check and arm, send paced frames, confirm them; `result` records it all."""

    def __init__(
        self,
        bus: ServoBus,
        calibration: Calibration,
        options: StreamOptions,
        feedback: FeedbackConfig,
        stop: DeferredStop,
        result: ReplayResult,
    ):
        self.bus, self.calibration, self.options, self.feedback = bus, calibration, options, feedback
        self.stop, self.result = stop, result
        self.ids = calibration.ids
        self.cpr = {s.id: s.counts_per_rad for s in calibration.servos}
        self.guard: SafetyGuard | None = None

    def prepare(self, counts: np.ndarray, safety: SafetyConfig, log) -> np.ndarray:
        """Check every servo, arm the safety guard at the read positions and plan the ramp (nothing moves yet);
        returns every frame to send: the ramp, then the tape."""
        start = check_servos(self.bus, self.calibration, safety, log)
        self.guard = SafetyGuard(self.calibration, safety.max_step_counts, start)
        ramp_frames = ramp(
            np.array([start[i] for i in self.ids]),
            counts[0],
            self.options.rate_hz,
            self.options.ramp_s,
            safety.max_step_counts,
        )
        self.result.ramp_frames = len(ramp_frames)
        log(
            f"ramp: {len(ramp_frames)} frames to the first pose; then {len(counts)} frames at {self.options.rate_hz:g} Hz"
        )
        return np.concatenate([ramp_frames, counts]) if len(ramp_frames) else counts

    def play(self, frames: np.ndarray, live: LiveLine) -> None:
        """Send the frames at the stream's rate until the last one or a requested stop."""
        result, options, feedback, stop = self.result, self.options, self.feedback, self.stop
        period = 1.0 / options.rate_hz
        t_first = None
        next_t = time.perf_counter()
        for k, frame in enumerate(frames):
            tape_k = k - result.ramp_frames
            now = time.perf_counter()
            if next_t > now:
                stop.sleep(next_t - now)
            if stop.requested:
                break
            monitor = feedback.monitor_every > 0 and tape_k > 0 and tape_k % feedback.monitor_every == 0
            if monitor and not options.wait_feedback:
                self.note(*self.read_error())
            t_sent = time.perf_counter()
            self.send(frame)
            if options.wait_feedback:
                self.settle()
            next_t += period
            if time.perf_counter() > next_t:
                next_t = time.perf_counter()  # late: go on from now rather than burst to catch up
            if tape_k < 0:
                live.update(f"ramp {k + 1}/{result.ramp_frames}")
                continue
            result.frames_sent = tape_k + 1
            if t_first is None:
                t_first = t_sent
            elapsed = t_sent - t_first
            result.seconds = elapsed
            result.rate_hz = tape_k / elapsed if elapsed > 0 else 0.0
            live.update(_status(result, self.cpr))

    def read_error(self) -> tuple[int, int]:
        """The tracking error: how far the worst servo is from its latest command, and which servo it is."""
        pos = self.bus.read_positions(self.ids)
        errors = {i: abs(pos[i] - self.guard.last[i]) for i in self.ids}
        worst = max(errors, key=errors.__getitem__)
        return errors[worst], worst

    def note(self, error: int, servo_id: int) -> None:
        result = self.result
        if result.worst_error_counts is None or error > result.worst_error_counts:
            result.worst_error_counts, result.worst_error_servo = error, servo_id

    def send(self, frame: np.ndarray) -> None:
        """One frame through the safety guard (which refuses or clamps it) to the bus."""
        targets = self.guard.check({i: int(c) for i, c in zip(self.ids, frame, strict=True)})
        if self.options.sync:
            self.bus.sync_move(targets, self.options.move_time_ms)
        else:
            for i, c in targets.items():
                self.bus.move(i, c, self.options.move_time_ms)
        self.result.commands_sent += 1

    def settle(self) -> None:
        """Wait (up to feedback.timeout_s, or a requested stop) until every servo is within tolerance."""
        deadline = time.monotonic() + self.feedback.timeout_s
        error = self.read_error()
        while error[0] > self.feedback.tolerance_counts and not self.stop.requested:
            if time.monotonic() > deadline:
                self.result.feedback_timeouts += 1
                break
            error = self.read_error()
        self.note(*error)


def stream(
    bus: ServoBus,
    calibration: Calibration,
    counts: np.ndarray,
    options: StreamOptions,
    safety: SafetyConfig,
    feedback: FeedbackConfig,
    *,
    log=print,
    live: LiveLine | None = None,
    stop: DeferredStop | None = None,
) -> ReplayResult:
    """Play planned counts on the bus; whatever happens, every servo gets torque off at the end.

    `stop` is the caller's signal deferral (the app's covers opening the bus and exiting too); without one,
    SIGINT and SIGTERM are deferred for the duration of this call.
    """
    if stop is None:
        with DeferredStop() as own:
            return stream(bus, calibration, counts, options, safety, feedback, log=log, live=live, stop=own)
    live = live or LiveLine(enabled=False)
    result = ReplayResult(total_frames=len(counts))
    player = _Player(bus, calibration, options, feedback, stop, result)
    # from the first read of the bus on, every exit (the end, a stop, a refusal, any exception) passes `finally`
    try:
        if stop.requested:
            raise KeyboardInterrupt  # asked to stop before anything moved
        frames = player.prepare(counts, safety, log)
        bus.set_torque(player.ids, True)
        player.play(frames, live)
        result.completed = not stop.requested
        result.reason = stop.reason
    except KeyboardInterrupt:
        result.reason = stop.reason or "interrupted (Ctrl-C)"
    except HardwareError as exc:
        result.reason = str(exc)
    finally:
        try:
            bus.torque_off(player.ids)
            result.torque_off = True
        except BusError as exc:
            result.reason = "; ".join(filter(None, [result.reason, f"torque off failed: {exc}"]))
        live.update(_status(result, player.cpr), final=True)
    return result


def _status(result: ReplayResult, cpr: dict[int, float]) -> str:
    text = f"frame {result.frames_sent}/{result.total_frames}  {result.rate_hz:6.1f} Hz"
    if result.worst_error_counts is not None:
        text += f"  worst error {result.worst_error_counts} counts"
        if result.worst_error_servo is not None:
            deg = math.degrees(result.worst_error_counts / cpr[result.worst_error_servo])
            text += f" ({deg:.1f} deg, servo {result.worst_error_servo})"
    return text


def summary(result: ReplayResult, calibration: Calibration) -> str:
    """The one-paragraph report printed at the end."""
    head = "completed" if result.completed else "STOPPED"
    parts = [
        f"{head}: {result.frames_sent}/{result.total_frames} frames in {result.seconds:.2f} s "
        f"({result.rate_hz:.1f} Hz achieved) after a {result.ramp_frames}-frame ramp"
    ]
    if result.worst_error_counts is not None:
        parts.append(f"worst tracking error {result.worst_error_counts} counts")
    if result.feedback_timeouts:
        parts.append(f"{result.feedback_timeouts} feedback waits timed out")
    if result.clamped_frames:
        parts.append(f"{result.clamped_frames} frames clamped")
    ids = calibration.ids
    parts.append(
        f"torque off sent to servos {', '.join(map(str, ids))}" if result.torque_off else "TORQUE OFF FAILED"
    )
    text = "; ".join(parts)
    return text + (f"\nreason: {result.reason}" if result.reason else "")
