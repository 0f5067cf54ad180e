"""The whole replay app (Hydra, pyserial's real Serial) in a subprocess, against a fake servo chain on a pty."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hardware_fixtures import JOINTS, calibration, expected_counts, sine_tape, write_calibration, write_tape

from selfexp.hardware.protocol import BROADCAST_ID, Command, Packet
from selfexp.hardware.sim import PtyServoChain, ServoChain
from selfexp.hardware.tape import SCHEMA_VERSION
from tests.conftest import default_sigint

REPO = Path(__file__).resolve().parents[1]
CAL = calibration()
MAX_STEP = 40
# the streaming tests' reply timeout: the app's 50 ms default is for a real bus; a simulated servo served by a
# thread or process of a loaded 2-core CI machine once missed it (no answer to POS_READ within 50 ms)
LOADED_MACHINE_TIMEOUT = "bus.timeout_s=0.5"


def app(tmp_path, *overrides: str, timeout: float = 60, wait: bool = True):
    cmd = [
        sys.executable,
        str(REPO / "hardware_replay" / "play.py"),
        f"hydra.run.dir={tmp_path / 'hydra'}",
        *overrides,
    ]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    if not wait:
        return subprocess.Popen(
            cmd,
            cwd=tmp_path,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            preexec_fn=default_sigint,
        )
    return subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=timeout)


def fake_chain(offset: int = 12) -> ServoChain:
    return ServoChain.from_positions({s.id: s.neutral + offset for s in CAL.servos})


def files(tmp_path, tape=None):
    return (
        f"tape={write_tape(tmp_path / 'tape.npz', tape)}",
        f"calibration={write_calibration(tmp_path / 'cal.yaml', CAL)}",
    )


def frames_of(packets: list[Packet]) -> np.ndarray:
    frames, current = [], {}
    for p in packets:
        if p.command == Command.MOVE_TIME_WAIT_WRITE:
            current[p.servo_id] = int.from_bytes(p.params[:2], "little")
        elif p.command == Command.MOVE_START:
            frames.append([current[i] for i in CAL.ids])
            current = {}
    return np.array(frames)


def assert_safe_and_unloaded(chain: ServoChain, start: int = 12) -> np.ndarray:
    """Every command in its window and step bound; after the last move, torque off reaches every servo."""
    packets = chain.packets()
    moves = [p for p in packets if p.command in (Command.MOVE_TIME_WRITE, Command.MOVE_TIME_WAIT_WRITE)]
    lo, hi = CAL.window
    for p in moves:
        k = CAL.ids.index(p.servo_id)
        assert lo[k] <= int.from_bytes(p.params[:2], "little") <= hi[k]
    frames = frames_of(packets)
    if len(frames):
        start_row = np.array([s.neutral + start for s in CAL.servos])
        assert np.abs(np.diff(np.vstack([start_row, frames]), axis=0)).max() <= MAX_STEP
    last_move = max((k for k, p in enumerate(packets) if p in moves), default=-1)
    unloaded = {p.servo_id for p in packets[last_move + 1 :] if p.command == Command.LOAD_OR_UNLOAD_WRITE}
    assert set(CAL.ids) | {BROADCAST_ID} <= unloaded
    return frames


@pytest.mark.slow
def test_default_run_plays_the_demo_on_the_simulated_bus(tmp_path):
    out = app(tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "completed: 150/150 frames" in out.stdout
    assert "torque off sent to servos 1, 2, 3, 4, 5, 6, 7, 8" in out.stdout
    assert re.search(r"frame \d+/150 +\d+\.\d Hz", out.stdout)  # the live line


def test_replay_over_a_pseudo_terminal_follows_the_tape(tmp_path):
    tape = sine_tape(frames=100)
    with PtyServoChain(fake_chain()) as pty:
        out = app(
            tmp_path,
            *files(tmp_path, tape),
            f"port={pty.port}",
            "rate_hz=250",
            "ramp_s=0.1",
            LOADED_MACHINE_TIMEOUT,
            "feedback.monitor_every=5",
            f"safety.max_step_counts={MAX_STEP}",
        )
        chain = pty.chain
    assert out.returncode == 0, out.stdout + out.stderr
    frames = assert_safe_and_unloaded(chain)
    np.testing.assert_array_equal(frames[-tape.num_frames :], expected_counts(tape, CAL))
    rate = float(re.search(r"\(([\d.]+) Hz achieved\)", out.stdout).group(1))
    assert rate > 100, out.stdout
    print(f"pty streaming: {rate} frames/s")


def test_injected_fault_stops_with_torque_off_and_names_the_servo(tmp_path):
    chain = fake_chain()
    chain.inject(2, "bad_checksum", after=30)
    with PtyServoChain(chain) as pty:
        out = app(
            tmp_path,
            *files(tmp_path, sine_tape(frames=300)),
            f"port={pty.port}",
            "rate_hz=250",
            "ramp_s=0.1",
            "feedback.monitor_every=3",
        )
    assert out.returncode == 1, out.stdout + out.stderr
    assert "servo 2: answered POS_READ with a bad checksum" in out.stdout
    assert "STOPPED" in out.stdout
    frames = assert_safe_and_unloaded(chain)
    assert 0 < len(frames) < 300


def test_ctrl_c_ends_with_torque_off(tmp_path):
    chain = fake_chain()
    with PtyServoChain(chain) as pty:
        proc = app(
            tmp_path,
            *files(tmp_path, sine_tape(frames=2000)),
            f"port={pty.port}",
            "rate_hz=200",
            "ramp_s=0.1",
            wait=False,
        )
        deadline = time.monotonic() + 30
        while len(chain.packets(Command.MOVE_START)) < 40 and time.monotonic() < deadline:
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=30)
    assert proc.returncode == 1, stdout
    assert "interrupted (Ctrl-C)" in stdout
    assert_safe_and_unloaded(chain)


def test_preflight_refuses_a_tape_that_leaves_the_window(tmp_path):
    with PtyServoChain(fake_chain()) as pty:
        out = app(tmp_path, *files(tmp_path, sine_tape(frames=60, amplitude=1.5)), f"port={pty.port}")
        received = pty.chain.packets()
    assert out.returncode == 2, out.stdout + out.stderr
    assert re.search(
        r"pre-flight: a_hip \(servo 1\): frames \d+-\d+ leave the window \[300, 700\]", out.stdout
    )
    assert "nothing was sent" in out.stdout
    assert received == []  # refused before the port was even opened


def test_clamp_mode_plays_and_reports(tmp_path):
    with PtyServoChain(fake_chain()) as pty:
        out = app(
            tmp_path,
            *files(tmp_path, sine_tape(frames=60, amplitude=1.5)),
            f"port={pty.port}",
            "safety.on_violation=clamp",
            "rate_hz=250",
            "ramp_s=0.1",
            LOADED_MACHINE_TIMEOUT,
        )
        chain = pty.chain
    assert out.returncode == 0, out.stdout + out.stderr
    assert re.search(r"clamped \d+ of 60 frames", out.stdout)
    assert_safe_and_unloaded(chain)


def test_tape_with_the_wrong_joints_is_refused(tmp_path):
    tape = sine_tape(joints=("a_hip", "b_hip", "z_knee"))
    out = app(tmp_path, *files(tmp_path, tape))
    assert out.returncode == 2
    assert "tape lacks c_ankle; calibration has no servo for z_knee" in out.stdout


def test_nan_frame_is_refused(tmp_path):
    q = sine_tape().q.copy()
    q[5, 1] = np.nan
    path = tmp_path / "nan.npz"
    np.savez(
        path,
        joint_names=np.array(JOINTS),
        dt=np.array(0.02),
        q=q,
        meta=np.array(json.dumps({"schema_version": SCHEMA_VERSION})),
    )
    out = app(tmp_path, f"tape={path}", f"calibration={write_calibration(tmp_path / 'cal.yaml', CAL)}")
    assert out.returncode == 2
    assert "frame 5, joint b_hip: angle is nan" in out.stdout


def test_a_misspelt_key_fails_at_start_up(tmp_path):
    out = app(tmp_path, "safety.max_stepp=3")
    assert out.returncode != 0
    assert "max_stepp" in out.stderr and "completed" not in out.stdout


def test_unknown_port_is_refused(tmp_path):
    out = app(tmp_path, "port=/dev/does-not-exist")
    assert out.returncode == 2
    assert "cannot open servo bus '/dev/does-not-exist'" in out.stdout


def test_app_against_another_program_on_the_far_side_of_a_pty(tmp_path):
    """`python -m selfexp.hardware.sim` serves a simulated robot on a pty, as a real robot would sit on /dev/ttyUSB0."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    sim = subprocess.Popen(
        [sys.executable, "-u", "-m", "selfexp.hardware.sim"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=default_sigint,
    )
    try:
        port = re.search(r"simulated servo chain on (\S+)", sim.stdout.readline()).group(1)
        out = app(tmp_path, f"port={port}", "rate_hz=200", "ramp_s=0.1", LOADED_MACHINE_TIMEOUT)
    finally:
        sim.send_signal(signal.SIGINT)
        tail, _ = sim.communicate(timeout=10)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "completed: 150/150 frames" in out.stdout
    received = int(re.search(r"received (\d+) packets", tail).group(1))
    assert received > 150 * 9  # 8 wait-writes and a MOVE_START per frame, plus reads and torque off
