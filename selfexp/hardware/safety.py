"""Safety limits: a per-frame change bound and an absolute window per servo, never bypassed.

Pre-flight, every frame of the planned counts is checked and every violation is reported; the replay
refuses to move unless ``on_violation=clamp``, which clamps (window first, then the step bound) and
says how many frames changed. At run time `SafetyGuard` checks each command again just before it is
written and raises instead of writing anything outside the limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from selfexp.hardware.calibration import Calibration
from selfexp.hardware.errors import SafetyError


@dataclass(frozen=True)
class Violation:
    """A run of consecutive frames where one servo breaks one limit."""

    joint: str
    servo_id: int
    kind: str  # "window" or "step"
    first_frame: int
    last_frame: int
    worst_frame: int
    worst_value: int
    limit: str

    def __str__(self) -> str:
        frames = (
            f"frame {self.first_frame}"
            if self.first_frame == self.last_frame
            else f"frames {self.first_frame}-{self.last_frame}"
        )
        what = "leave the window" if self.kind == "window" else "change by more than"
        if self.kind == "window":
            worst = f"worst {self.worst_value} counts at frame {self.worst_frame}"
        else:
            worst = f"worst step {self.worst_value} counts at frame {self.worst_frame}"
        return f"{self.joint} (servo {self.servo_id}): {frames} {what} {self.limit} ({worst})"


@dataclass
class PreflightReport:
    """Every limit the planned counts would break, and what clamping changed."""

    violations: list[Violation] = field(default_factory=list)
    clamped_frames: int = 0
    num_frames: int = 0

    @property
    def ok(self) -> bool:
        return not self.violations

    def lines(self) -> list[str]:
        """One line per violation (consecutive frames of one servo and limit grouped)."""
        return [str(v) for v in self.violations]


def _runs(frames: np.ndarray) -> list[tuple[int, int]]:
    """Consecutive stretches of a sorted frame index array, as (first, last)."""
    if len(frames) == 0:
        return []
    breaks = np.flatnonzero(np.diff(frames) != 1)
    starts = np.concatenate([[0], breaks + 1])
    ends = np.concatenate([breaks, [len(frames) - 1]])
    return [(int(frames[s]), int(frames[e])) for s, e in zip(starts, ends, strict=True)]


def find_violations(counts: np.ndarray, calibration: Calibration, max_step: int) -> list[Violation]:
    """Every (frame, servo) of ``counts`` (T x servos, bus order) outside a window or step bound."""
    lo, hi = calibration.window
    out: list[Violation] = []
    steps = np.abs(np.diff(counts, axis=0))
    for k, servo in enumerate(calibration.servos):
        col = counts[:, k]
        outside = np.flatnonzero((col < lo[k]) | (col > hi[k]))
        for a, b in _runs(outside):
            seg = col[a : b + 1]
            excess = np.maximum(lo[k] - seg, seg - hi[k])
            w = a + int(np.argmax(excess))
            out.append(
                Violation(
                    servo.joint, servo.id, "window", a, b, w, int(col[w]), f"[{servo.min}, {servo.max}]"
                )
            )
        # a step violation is reported at the frame it arrives at
        jumps = np.flatnonzero(steps[:, k] > max_step) + 1
        for a, b in _runs(jumps):
            w = a + int(np.argmax(steps[a - 1 : b, k]))
            out.append(
                Violation(servo.joint, servo.id, "step", a, b, w, int(steps[w - 1, k]), f"{max_step} counts")
            )
    return sorted(out, key=lambda v: (v.first_frame, v.servo_id, v.kind))


def clamp(counts: np.ndarray, calibration: Calibration, max_step: int) -> np.ndarray:
    """Counts moved into each window, then rate-limited frame by frame to the step bound."""
    lo, hi = calibration.window
    out = np.clip(counts, lo, hi)
    # the window is an interval, so a bounded step between two in-window values stays in the window
    for t in range(1, len(out)):
        out[t] = out[t - 1] + np.clip(out[t] - out[t - 1], -max_step, max_step)
    return out


def preflight(
    counts: np.ndarray, calibration: Calibration, max_step: int, on_violation: str
) -> tuple[np.ndarray, PreflightReport]:
    """Check planned counts; return the counts to play (clamped if asked) and the report."""
    if max_step < 1:
        raise SafetyError(f"safety.max_step_counts must be >= 1 (got {max_step})")
    report = PreflightReport(find_violations(counts, calibration, max_step), num_frames=len(counts))
    if report.ok or on_violation != "clamp":
        return counts, report
    clamped = clamp(counts, calibration, max_step)
    report.clamped_frames = int(np.any(clamped != counts, axis=1).sum())
    if find_violations(clamped, calibration, max_step):
        raise SafetyError(
            "clamping left counts outside the limits (a calibration window narrower than one step?)"
        )
    return clamped, report


class SafetyGuard:
    """The last check before the bus: every command inside its window and within a step of the last one."""

    def __init__(self, calibration: Calibration, max_step: int, start: dict[int, int]):
        self.calibration = calibration
        self.max_step = int(max_step)
        self.last = dict(start)
        self.commands_checked = 0

    def check(self, targets: dict[int, int]) -> dict[int, int]:
        """Return the targets unchanged when safe; raise SafetyError naming the servo otherwise."""
        for servo in self.calibration.servos:
            if servo.id not in targets:
                continue
            target = int(targets[servo.id])
            if not servo.min <= target <= servo.max:
                raise SafetyError(
                    f"servo {servo.id} ({servo.joint}): command {target} is outside its window "
                    f"[{servo.min}, {servo.max}]; not sent"
                )
            if abs(target - self.last[servo.id]) > self.max_step:
                raise SafetyError(
                    f"servo {servo.id} ({servo.joint}): command {target} is {abs(target - self.last[servo.id])} "
                    f"counts from the last one ({self.last[servo.id]}), more than {self.max_step}; not sent"
                )
        self.last.update({i: int(v) for i, v in targets.items()})
        self.commands_checked += len(targets)
        return targets
