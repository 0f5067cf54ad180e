"""The streaming loop on the simulated bus: follows the tape inside the limits, and always ends with torque off."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from hardware_fixtures import calibration, expected_counts, sine_tape

from selfexp.hardware.bus import SimulatedBus
from selfexp.hardware.config import FeedbackConfig, OnViolation, SafetyConfig
from selfexp.hardware.errors import BusError
from selfexp.hardware.protocol import BROADCAST_ID, Command, Packet
from selfexp.hardware.replay import StreamOptions, plan, stream, summary
from selfexp.hardware.sim import ServoChain
from selfexp.hardware.stopping import DeferredStop

CAL = calibration()
SAFETY = SafetyConfig(max_step_counts=40)
FAST = StreamOptions(rate_hz=500.0, move_time_ms=2, ramp_s=0.02)


def make_chain(offset: int = 15) -> ServoChain:
    return ServoChain.from_positions({s.id: s.neutral + offset for s in CAL.servos})


def commanded_frames(packets: list[Packet]) -> np.ndarray:
    """Frames as the servos saw them: the wait-writes between two broadcast MOVE_STARTs."""
    frames, current = [], {}
    for p in packets:
        if p.command == Command.MOVE_TIME_WAIT_WRITE:
            current[p.servo_id] = int.from_bytes(p.params[:2], "little")
        elif p.command == Command.MOVE_START:
            assert p.servo_id == BROADCAST_ID and set(current) == set(CAL.ids)
            frames.append([current[i] for i in CAL.ids])
            current = {}
    return np.array(frames)


def assert_torque_off_last(packets: list[Packet]) -> None:
    last_move = max(
        (
            k
            for k, p in enumerate(packets)
            if p.command in (Command.MOVE_TIME_WRITE, Command.MOVE_TIME_WAIT_WRITE)
        ),
        default=-1,
    )
    unloaded = {
        p.servo_id
        for p in packets[last_move + 1 :]
        if p.command == Command.LOAD_OR_UNLOAD_WRITE and p.params == b"\0"
    }
    assert set(CAL.ids) | {BROADCAST_ID} <= unloaded


def play(chain, tape=None, options=FAST, safety=SAFETY, feedback=None, bus=None):
    counts, report = plan(tape or sine_tape(), CAL, safety)
    assert report.ok
    bus = bus or SimulatedBus(chain, timeout_s=0.02)
    return counts, stream(
        bus, CAL, counts, options, safety, feedback or FeedbackConfig(monitor_every=5), log=lambda s: None
    )


def test_replay_follows_the_tape_within_the_limits():
    chain = make_chain()
    tape = sine_tape()
    counts, result = play(chain, tape)
    assert result.completed and result.torque_off and result.reason == ""
    assert result.frames_sent == tape.num_frames
    frames = commanded_frames(chain.packets())
    np.testing.assert_array_equal(frames[-tape.num_frames :], expected_counts(tape, CAL))
    start = np.array([s.neutral + 15 for s in CAL.servos])
    everything = np.vstack([start, frames])
    assert np.abs(np.diff(everything, axis=0)).max() <= SAFETY.max_step_counts
    lo, hi = CAL.window
    assert ((frames >= lo) & (frames <= hi)).all()
    assert_torque_off_last(chain.packets())
    assert result.worst_error_counts is not None and result.rate_hz > 0


def test_ramp_is_slow_and_ends_on_the_first_frame():
    chain = make_chain(offset=100)  # far from the first pose: the step bound sets the ramp length
    tape = sine_tape()
    _, result = play(chain, tape)
    frames = commanded_frames(chain.packets())
    ramp = frames[: result.ramp_frames]
    assert result.ramp_frames >= 100 // SAFETY.max_step_counts
    assert (np.diff(ramp, axis=0) <= 0).all()  # monotonic towards neutral
    np.testing.assert_array_equal(frames[result.ramp_frames], expected_counts(tape, CAL)[0])


def test_unsynchronised_moves():
    chain = make_chain()
    _, result = play(chain, options=StreamOptions(500.0, 2, sync=False, ramp_s=0.0))
    assert result.completed
    commands = {p.command for p in chain.packets()}
    assert Command.MOVE_TIME_WRITE in commands and Command.MOVE_START not in commands


def test_wait_feedback_reads_after_every_frame():
    chain = make_chain(offset=0)
    feedback = FeedbackConfig(tolerance_counts=3, timeout_s=0.2)
    _, result = play(
        chain, options=StreamOptions(200.0, 5, wait_feedback=True, ramp_s=0.0), feedback=feedback
    )
    assert result.completed
    reads = len(chain.packets(Command.POS_READ))
    assert reads >= (result.frames_sent + result.ramp_frames) * len(CAL.servos)
    assert result.worst_error_counts <= 3 or result.feedback_timeouts > 0


@pytest.mark.parametrize("fault", ["silent", "bad_checksum", "wrong_id"])
def test_fault_stops_with_torque_off_and_names_the_servo(fault):
    chain = make_chain()
    chain.inject(2, fault, after=40)
    _, result = play(chain, sine_tape(frames=200))
    assert not result.completed and result.torque_off
    assert result.reason.startswith("servo 2:")
    assert 0 < result.frames_sent < 200
    assert_torque_off_last(chain.packets())


def test_start_outside_the_window_refuses_before_moving():
    chain = make_chain(offset=250)
    _, result = play(chain)
    assert not result.completed and result.commands_sent == 0
    assert "servo 1 (a_hip) reads 750, outside its window [300, 700]" in result.reason
    assert not chain.packets(Command.MOVE_TIME_WAIT_WRITE)
    assert_torque_off_last(chain.packets())


def test_low_voltage_refuses():
    chain = make_chain()
    chain.servos[3].vin_mv = 5000
    _, result = play(chain, safety=SafetyConfig(min_voltage_v=6.0))
    assert "servo 3 (c_ankle): 5.00 V is below safety.min_voltage_v=6.0" in result.reason


class InterruptingBus(SimulatedBus):
    """Raises what Ctrl-C (or an unexpected bug) raises, in the middle of the replay."""

    def __init__(self, chain, exc, after):
        super().__init__(chain)
        self.exc, self.after = exc, after

    def sync_move(self, targets, time_ms):
        self.after -= 1
        if self.after == 0:
            raise self.exc
        super().sync_move(targets, time_ms)


def test_ctrl_c_ends_with_torque_off():
    chain = make_chain()
    _, result = play(chain, bus=InterruptingBus(chain, KeyboardInterrupt(), after=20))
    assert not result.completed and result.reason == "interrupted (Ctrl-C)"
    assert_torque_off_last(chain.packets())


def test_unexpected_error_still_ends_with_torque_off():
    chain = make_chain()
    with pytest.raises(RuntimeError, match="boom"):
        play(chain, bus=InterruptingBus(chain, RuntimeError("boom"), after=5))
    assert_torque_off_last(chain.packets())


def test_a_stop_asked_before_the_start_moves_nothing_and_unloads():
    """A SIGTERM that arrived before stream() began (while the app opened the port): no move, torque off."""
    chain = make_chain()
    with DeferredStop() as stop:
        os.kill(os.getpid(), signal.SIGTERM)
        counts, _ = plan(sine_tape(), CAL, SAFETY)
        result = stream(
            SimulatedBus(chain), CAL, counts, FAST, SAFETY, FeedbackConfig(), log=lambda s: None, stop=stop
        )
    assert not result.completed and result.reason == "stopped by SIGTERM"
    assert result.commands_sent == 0 and not chain.packets(Command.MOVE_TIME_WAIT_WRITE)
    assert result.torque_off
    assert_torque_off_last(chain.packets())


def test_a_frame_the_guard_refuses_mid_tape_stops_with_torque_off():
    """Counts that bypass the plan's check (a jump past the step bound at frame 30) are refused as they are sent."""
    chain = make_chain()
    counts, _ = plan(sine_tape(frames=100), CAL, SAFETY)
    counts[30:] = np.clip(counts[30:] + 150, *CAL.window)
    result = stream(SimulatedBus(chain), CAL, counts, FAST, SAFETY, FeedbackConfig(), log=lambda s: None)
    assert not result.completed and result.torque_off
    assert result.reason.startswith("servo 1 (a_hip): command") and result.reason.endswith(
        "more than 40; not sent"
    )
    assert result.frames_sent == 30
    assert_torque_off_last(chain.packets())


class TorqueOffFails(SimulatedBus):
    def torque_off(self, servo_ids):
        raise BusError("servo 4: no reply")


def test_a_failed_torque_off_is_reported_as_such():
    chain = make_chain()
    _, result = play(chain, bus=TorqueOffFails(chain))
    assert not result.torque_off and result.reason == "torque off failed: servo 4: no reply"
    assert "TORQUE OFF FAILED" in summary(result, CAL)


def test_clamped_plan_plays_inside_the_limits():
    tape = sine_tape(amplitude=1.5)  # leaves the +-200 count windows
    safety = SafetyConfig(max_step_counts=40, on_violation=OnViolation.clamp)
    counts, report = plan(tape, CAL, safety)
    assert not report.ok and report.clamped_frames > 0
    chain = make_chain()
    result = stream(SimulatedBus(chain), CAL, counts, FAST, safety, FeedbackConfig(), log=lambda s: None)
    assert result.completed
    frames = commanded_frames(chain.packets())
    lo, hi = CAL.window
    assert ((frames >= lo) & (frames <= hi)).all()
