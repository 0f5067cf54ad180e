"""Checks against a real servo bus: read-only, skipped unless SELFEXP_PORT names the port (e.g. /dev/ttyUSB0).

SELFEXP_CALIBRATION may name the robot's calibration file (default: the bundled quadruped_hw example).
"""

from __future__ import annotations

import os

import pytest

from selfexp.hardware.bus import SerialBus
from selfexp.hardware.calibration import bundled_calibration_path, load_calibration

PORT = os.environ.get("SELFEXP_PORT", "")
pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not PORT, reason="set SELFEXP_PORT to test a real servo bus"),
]


@pytest.fixture
def bus():
    with SerialBus(PORT, timeout_s=0.1, retries=2) as b:
        yield b


def test_every_calibrated_servo_answers_inside_its_window(bus):
    cal = load_calibration(os.environ.get("SELFEXP_CALIBRATION") or bundled_calibration_path())
    for s in cal.servos:
        position = bus.read_position(s.id)
        assert s.min <= position <= s.max, (
            f"servo {s.id} ({s.joint}) reads {position}, window [{s.min}, {s.max}]"
        )
        assert 4.5 <= bus.read_voltage(s.id) <= 14.0, f"servo {s.id}: supply voltage out of the servo's range"
        assert 0 < bus.read_temperature(s.id) < 85, f"servo {s.id}: temperature out of range"


def test_torque_off_leaves_every_servo_limp(bus):
    cal = load_calibration(os.environ.get("SELFEXP_CALIBRATION") or bundled_calibration_path())
    bus.torque_off(cal.ids)
    for s in cal.servos:
        assert bus.read_torque(s.id) is False, f"servo {s.id} ({s.joint}) still has torque on"
