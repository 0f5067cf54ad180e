"""Issue 15's fault rows for the replay app, each run as a user runs it: the real app in a subprocess.

The interrupt rows stream to the simulated servo chain behind a pseudo-terminal and check the bytes that
reached the wire; the refusal rows check the exit code (2), a one-line message and that nothing was written.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hardware_fixtures import JOINTS, sine_tape, write_calibration
from test_hardware_record import synthetic_run
from test_replay_app import (
    CAL,
    LOADED_MACHINE_TIMEOUT,
    REPO,
    app,
    assert_safe_and_unloaded,
    fake_chain,
    files,
)

from selfexp.hardware.protocol import Command
from selfexp.hardware.sim import PtyServoChain
from selfexp.hardware.tape import SCHEMA_VERSION, load_tape
from selfexp.runlock import RunLock

# (first, second, gap between them in seconds): gaps around the 20 us of a forwarded Ctrl-C
DOUBLE_SIGNALS = [
    (signal.SIGINT, signal.SIGINT, 0.0),
    (signal.SIGINT, signal.SIGINT, 20e-6),
    (signal.SIGINT, signal.SIGINT, 1e-3),
    (signal.SIGTERM, signal.SIGINT, 0.0),
    (signal.SIGTERM, signal.SIGINT, 20e-6),
    (signal.SIGTERM, signal.SIGTERM, 1e-3),
]


def _busy_wait(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


@pytest.mark.parametrize(("first", "second", "gap"), DOUBLE_SIGNALS)
def test_two_signals_back_to_back_still_unload_every_servo(tmp_path, first, second, gap):
    chain = fake_chain()
    with PtyServoChain(chain) as pty:
        proc = app(
            tmp_path,
            *files(tmp_path, sine_tape(frames=3000)),
            f"port={pty.port}",
            "rate_hz=200",
            "ramp_s=0.1",
            LOADED_MACHINE_TIMEOUT,
            wait=False,
        )
        deadline = time.monotonic() + 60
        while len(chain.packets(Command.MOVE_START)) < 30 and time.monotonic() < deadline:
            time.sleep(0.02)
        os.kill(proc.pid, first)
        _busy_wait(gap)
        os.kill(proc.pid, second)
        stdout, _ = proc.communicate(timeout=60)
        time.sleep(0.1)  # the pty thread hands over the last bytes
    assert proc.returncode == 1, stdout
    assert "Traceback" not in stdout, stdout
    reason = stdout.split("reason: ")[-1]
    if first == second == signal.SIGINT:
        assert reason.startswith("interrupted (Ctrl-C)"), stdout
    else:
        assert reason.startswith("stopped by") and "SIGTERM" in reason, stdout
    assert f"torque off sent to servos {', '.join(map(str, CAL.ids))}" in stdout, stdout
    assert_safe_and_unloaded(chain)


# every numeric key of the replay schema, out of range or of the wrong sign: (override, what the line says)
BAD_VALUES = [
    ("rate_hz=0", "rate_hz=0.0: must be > 0"),
    ("rate_hz=-5", "rate_hz=-5.0: must be > 0"),
    ("rate_hz=inf", "rate_hz=inf: must be > 0"),
    ("move_time_ms=-1", "move_time_ms=-1: must be in 0..30000"),
    ("ramp_s=-1", "ramp_s=-1.0: must be in 0..60"),
    ("baud=0", "baud=0: must be >= 1"),
    ("bus.timeout_s=0", "bus.timeout_s=0.0: must be > 0"),
    ("bus.retries=-1", "bus.retries=-1: must be in 0..100"),
    ("feedback.tolerance_counts=-3", "feedback.tolerance_counts=-3: must be in 0..1000"),
    ("feedback.timeout_s=0", "feedback.timeout_s=0.0: must be > 0"),
    ("feedback.monitor_every=-1", "feedback.monitor_every=-1: must be >= 0"),
    ("safety.max_step_counts=0", "safety.max_step_counts=0: must be in 1..1000"),
    ("safety.min_voltage_v=-1", "safety.min_voltage_v=-1.0: must be in 0..30"),
    ("safety.max_temperature_c=500", "safety.max_temperature_c=500: must be in 0..100"),
    ("sim.start_offset_counts=-1", "sim.start_offset_counts=-1: must be in 0..1000"),
    ("sim.seed=-1", "sim.seed=-1: must be >= 0"),
    ("record.steps=0", "record.steps=0: must be >= 1"),
    ("record.seed=-1", "record.seed=-1: must be >= 0"),
    ("+safety.max_stepcounts=3", "+safety.max_stepcounts=3: not a key of the replay app"),
    ("+speed=2", "+speed=2: not a key of the replay app"),
]


def assert_one_line_refusal(out, expected: str) -> None:
    assert out.returncode == 2, out.stdout + out.stderr
    text = out.stdout + out.stderr
    assert "Traceback" not in text, text
    lines = [line for line in text.splitlines() if "refused" in line]
    assert len(lines) == 1 and expected in lines[0], text


@pytest.mark.parametrize(("override", "expected"), BAD_VALUES)
def test_a_bad_value_is_refused_before_the_port_is_opened(tmp_path, override, expected):
    with PtyServoChain(fake_chain()) as pty:
        out = app(tmp_path, *files(tmp_path), f"port={pty.port}", override)
        received = pty.chain.packets()
    assert_one_line_refusal(out, expected)
    assert received == []


def test_a_bad_value_in_record_mode_writes_no_tape(tmp_path):
    tape = tmp_path / "out.npz"
    out = app(tmp_path, "mode=record", f"record.source={tmp_path}", f"tape={tape}", "record.steps=-4")
    assert_one_line_refusal(out, "record.steps=-4: must be >= 1")
    assert not tape.exists()


@pytest.mark.parametrize("angle", [1e300, -1e300])
def test_a_huge_angle_is_refused_naming_the_joint_and_the_angle(tmp_path, angle):
    q = sine_tape().q.copy()
    q[7, 2] = angle
    q[9, 0] = angle
    path = tmp_path / "huge.npz"
    np.savez(path, joint_names=np.array(JOINTS), dt=np.array(0.02), q=q,
             meta=np.array(json.dumps({"schema_version": SCHEMA_VERSION})))  # fmt: skip
    with PtyServoChain(fake_chain()) as pty:
        out = app(tmp_path, f"tape={path}", f"calibration={write_calibration(tmp_path / 'cal.yaml', CAL)}",
                  f"port={pty.port}")  # fmt: skip
        received = pty.chain.packets()
    assert_one_line_refusal(out, f"frame 7, joint c_ankle: angle {angle:g} rad is not a joint angle")
    assert "2 such values in 2 frames" in out.stdout
    assert "922337" not in out.stdout  # no overflowed count
    assert received == []


def hashes(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in root.rglob("*")
        if p.is_file()
    }


def test_record_into_a_read_only_run_directory_is_one_line(tmp_path):
    if (
        shutil.which("unshare") is None
        or subprocess.run(["unshare", "-rm", "true"], capture_output=True).returncode
    ):
        pytest.skip("needs util-linux unshare and user namespaces for a read-only bind mount")
    run = synthetic_run(tmp_path)
    before = hashes(run)
    cmd = [sys.executable, str(REPO / "hardware_replay" / "play.py"), f"hydra.run.dir={tmp_path / 'h'}",
           "mode=record", f"record.source={run}", "record.steps=20"]  # fmt: skip
    inner = " ".join(f"'{a}'" for a in cmd)
    # root ignores file modes, so the run directory is made read-only by a read-only bind mount of it
    sh = f"mount --bind '{run}' '{run}' && mount -o remount,ro,bind '{run}' && exec {inner}"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(["unshare", "-rm", "sh", "-c", sh], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=120)  # fmt: skip
    tape = run / "tapes" / "p001_c00_wiggle_a0.npz"
    assert_one_line_refusal(out, f"{tape}: cannot write the tape, {run} is not writable; pass tape=<path>")
    assert "recording" not in out.stdout  # refused before the rollout
    assert hashes(run) == before


def test_record_of_a_run_still_being_written_says_so_and_records(tmp_path):
    run = synthetic_run(tmp_path)
    tape = tmp_path / "t.npz"
    with RunLock(run):  # this test process plays the training job that is still writing the run
        out = app(tmp_path, "mode=record", f"record.source={run}", "record.steps=20", f"tape={tape}")
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"{run} is still being written (pid {os.getpid()} on host " in out.stdout
    assert "Traceback" not in out.stdout + out.stderr
    assert load_tape(tape).num_frames == 20


def test_ctrl_c_during_a_recording_is_one_line_and_writes_no_tape(tmp_path):
    run = synthetic_run(tmp_path)
    tape = tmp_path / "t.npz"
    proc = app(
        tmp_path, "mode=record", f"record.source={run}", "record.steps=200000", f"tape={tape}", wait=False
    )
    seen = []
    for line in proc.stdout:
        seen.append(line)
        if "recording" in line:
            break
    time.sleep(1.0)  # inside the rollout
    proc.send_signal(signal.SIGINT)
    rest, _ = proc.communicate(timeout=60)
    text = "".join(seen) + rest
    assert proc.returncode == 130, text
    assert "Traceback" not in text
    assert "interrupted (Ctrl-C): nothing was sent to the servos and no tape was written" in text
    assert not tape.exists() and not list(tmp_path.glob("t.npz*"))
