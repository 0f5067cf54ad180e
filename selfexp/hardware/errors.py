"""Errors of the hardware replay, each with a one-line message that names the servo, joint or frame."""

from __future__ import annotations


class HardwareError(Exception):
    """Base class: something that stops a replay before or while it moves the servos."""


class ProtocolError(HardwareError, ValueError):
    """Bytes that are not a valid bus-servo packet, or a value the protocol cannot carry."""


class BusError(HardwareError):
    """A servo that does not answer, answers with a bad checksum or from the wrong id, or a port that fails."""

    def __init__(self, message: str, servo_id: int | None = None):
        super().__init__(message)
        self.servo_id = servo_id


class TapeError(HardwareError, ValueError):
    """A tape file that is missing, malformed, of another schema version, or has non-finite angles."""


class CalibrationError(HardwareError, ValueError):
    """A calibration file with a missing, unknown or out-of-range entry, or joints that do not fit a tape."""


class SafetyError(HardwareError):
    """A command or start state outside the safety limits; nothing outside them is ever written."""


class RecordError(HardwareError, ValueError):
    """A checkpoint that cannot be recorded: not found, or of a robot without a hardware counterpart."""
