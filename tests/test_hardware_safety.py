"""Safety: pre-flight reports every violation, clamp mode stays inside the limits, the guard never lets one out."""

from __future__ import annotations

import numpy as np
import pytest
from hardware_fixtures import calibration
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from selfexp.hardware.errors import SafetyError
from selfexp.hardware.replay import ramp
from selfexp.hardware.safety import SafetyGuard, clamp, find_violations, preflight

CAL = calibration(window=100)  # windows [400, 600]


def counts_with(frames: int = 10, **cols) -> np.ndarray:
    c = np.full((frames, 3), 500)
    for k, v in cols.items():
        c[:, int(k[1:])] = v
    return c


def test_clean_counts_pass():
    counts, report = preflight(counts_with(), CAL, 40, "refuse")
    assert report.ok and report.lines() == []


def test_every_window_violation_is_reported_with_frames_and_joint():
    c = counts_with()
    c[3:6, 1] = [590, 610, 620]  # leaves the window on frames 4-5
    c[9, 2] = 380
    _, report = preflight(c, CAL, 1000, "refuse")
    lines = report.lines()
    assert lines == [
        "b_hip (servo 2): frames 4-5 leave the window [400, 600] (worst 620 counts at frame 5)",
        "c_ankle (servo 3): frame 9 leave the window [400, 600] (worst 380 counts at frame 9)",
    ]


def test_step_violations_are_reported_at_the_frame_they_arrive():
    c = counts_with()
    c[4:, 0] = 560
    _, report = preflight(c, CAL, 40, "refuse")
    assert report.lines() == [
        "a_hip (servo 1): frame 4 change by more than 40 counts (worst step 60 counts at frame 4)"
    ]


def test_refuse_returns_the_counts_unchanged():
    c = counts_with(c0=700)
    out, report = preflight(c, CAL, 40, "refuse")
    assert not report.ok and report.clamped_frames == 0
    np.testing.assert_array_equal(out, c)


def test_clamp_reports_how_many_frames_changed():
    c = counts_with()
    c[5:8, 0] = 650
    out, report = preflight(c, CAL, 40, "clamp")
    assert not report.ok  # the violations are still listed
    assert report.clamped_frames == 5  # 5-7 clamped into the window and rate-limited, 8-9 rate-limited back
    assert find_violations(out, CAL, 40) == []
    np.testing.assert_array_equal(out[:, 0], [500] * 5 + [540, 580, 600, 560, 520])


@given(
    hnp.arrays(np.int64, st.tuples(st.integers(1, 30), st.just(3)), elements=st.integers(0, 1000)),
    st.integers(1, 80),
)
def test_clamped_counts_never_break_a_limit(counts, max_step):
    out = clamp(counts, CAL, max_step)
    assert find_violations(out, CAL, max_step) == []
    lo, hi = CAL.window
    assert ((out >= lo) & (out <= hi)).all()


@given(
    st.lists(st.integers(400, 600), min_size=3, max_size=3),
    st.lists(st.integers(400, 600), min_size=3, max_size=3),
    st.floats(0, 2),
    st.integers(1, 60),
)
def test_ramp_steps_stay_within_the_bound(start, first, ramp_s, max_step):
    start, first = np.array(start), np.array(first)
    frames = np.vstack([start, ramp(start, first, 50.0, ramp_s, max_step), first])
    assert np.abs(np.diff(frames, axis=0)).max(initial=0) <= max_step


def test_guard_raises_instead_of_sending():
    guard = SafetyGuard(CAL, 40, {1: 500, 2: 500, 3: 500})
    assert guard.check({1: 530, 2: 470, 3: 500}) == {1: 530, 2: 470, 3: 500}
    with pytest.raises(SafetyError, match=r"servo 1 \(a_hip\): command 571 is 41 counts from the last one"):
        guard.check({1: 571, 2: 470, 3: 500})
    with pytest.raises(
        SafetyError, match=r"servo 3 \(c_ankle\): command 399 is outside its window \[400, 600\]"
    ):
        SafetyGuard(CAL, 1000, {1: 500, 2: 500, 3: 500}).check({3: 399})
    assert guard.last == {1: 530, 2: 470, 3: 500}  # a refused command is not remembered as sent


def test_step_bound_must_be_positive():
    with pytest.raises(SafetyError, match="max_step_counts must be >= 1"):
        preflight(counts_with(), CAL, 0, "refuse")
