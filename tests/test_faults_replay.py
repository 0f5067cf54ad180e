"""Issue 15's fault rows for the replay app, each run as a user runs it: the real app in a subprocess.

The interrupt rows stream to the simulated servo chain behind a pseudo-terminal and check the bytes that
reached the wire; the refusal rows check the exit code (2), a one-line message and that nothing was written.
"""

from __future__ import annotations

import os
import signal
import time

import pytest
from hardware_fixtures import sine_tape
from test_replay_app import CAL, LOADED_MACHINE_TIMEOUT, app, assert_safe_and_unloaded, fake_chain, files

from selfexp.hardware.protocol import Command
from selfexp.hardware.sim import PtyServoChain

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
