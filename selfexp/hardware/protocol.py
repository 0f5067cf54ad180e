"""Hiwonder / LewanSoul bus-servo packets (LX-16A family; the HTD-45H speaks the same protocol).

A packet is ``55 55 | id | length | command | params... | checksum`` where ``length = 3 + len(params)``
(it counts itself, the command, the params and the checksum) and ``checksum = ~(id + length + command +
sum(params)) & 0xFF``. 16-bit values are little-endian. Id 254 (0xFE) is the broadcast id.

Written by hand: no maintained library exposes this framing with a resynchronising reader we can test.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from selfexp.hardware.errors import ProtocolError

HEADER = b"\x55\x55"
BROADCAST_ID = 0xFE
MAX_SERVO_ID = 253
# the longest parameter block of any command is 4 bytes; a little slack so unknown commands still frame
MAX_PARAMS = 7
MIN_LENGTH = 3
MAX_LENGTH = MIN_LENGTH + MAX_PARAMS
# position and move-time ranges the servo firmware accepts
POSITION_MIN, POSITION_MAX = 0, 1000
MOVE_TIME_MAX_MS = 30000


class Command(enum.IntEnum):
    """Command ids of the bus-servo protocol that the replay uses."""

    MOVE_TIME_WRITE = 1
    MOVE_TIME_READ = 2
    MOVE_TIME_WAIT_WRITE = 7
    MOVE_START = 11
    MOVE_STOP = 12
    ID_READ = 14
    TEMP_READ = 26
    VIN_READ = 27
    POS_READ = 28
    LOAD_OR_UNLOAD_WRITE = 31
    LOAD_OR_UNLOAD_READ = 32


# number of parameter bytes in a servo's reply to each read command
REPLY_PARAMS = {
    Command.MOVE_TIME_READ: 4,
    Command.ID_READ: 1,
    Command.TEMP_READ: 1,
    Command.VIN_READ: 2,
    Command.POS_READ: 2,
    Command.LOAD_OR_UNLOAD_READ: 1,
}


@dataclass(frozen=True)
class Packet:
    """One bus-servo packet: the servo id, the command id and the raw parameter bytes."""

    servo_id: int
    command: int
    params: bytes = b""

    def __post_init__(self) -> None:
        if not 0 <= self.servo_id <= BROADCAST_ID:
            raise ProtocolError(f"servo id {self.servo_id} outside 0..{BROADCAST_ID}")
        if not 0 <= self.command <= 255:
            raise ProtocolError(f"command {self.command} outside 0..255")
        if len(self.params) > MAX_PARAMS:
            raise ProtocolError(f"{len(self.params)} parameter bytes (at most {MAX_PARAMS})")

    def __repr__(self) -> str:
        try:
            name = Command(self.command).name
        except ValueError:
            name = str(self.command)
        return f"Packet(id={self.servo_id}, {name}, params={self.params.hex(' ') or '-'})"


def checksum(body: bytes) -> int:
    """The protocol checksum of ``id, length, command, params``: the inverted low byte of their sum."""
    return (~sum(body)) & 0xFF


def encode(packet: Packet) -> bytes:
    """The wire bytes of a packet."""
    body = bytes((packet.servo_id, MIN_LENGTH + len(packet.params), packet.command)) + packet.params
    return HEADER + body + bytes((checksum(body),))


def decode(data: bytes) -> Packet:
    """Parse exactly one packet, raising ProtocolError that says what is wrong with the bytes."""
    data = bytes(data)
    if len(data) < 6 or data[:2] != HEADER:
        raise ProtocolError(f"not a packet (no 55 55 header or too short): {data.hex(' ')}")
    length = data[3]
    if not MIN_LENGTH <= length <= MAX_LENGTH or len(data) != 3 + length:
        raise ProtocolError(f"length byte {length} does not match {len(data)} bytes: {data.hex(' ')}")
    if data[-1] != checksum(data[2:-1]):
        raise ProtocolError(f"bad checksum {data[-1]:02X} (expected {checksum(data[2:-1]):02X})")
    return Packet(data[2], data[4], data[5:-1])


def u16(value: int) -> bytes:
    """A value as the protocol's little-endian 16 bits (negative values as two's complement)."""
    if not -0x8000 <= value <= 0xFFFF:
        raise ProtocolError(f"{value} does not fit in 16 bits")
    return (value & 0xFFFF).to_bytes(2, "little")


def _check_position(position: int) -> int:
    position = int(position)
    if not POSITION_MIN <= position <= POSITION_MAX:
        raise ProtocolError(f"position {position} outside {POSITION_MIN}..{POSITION_MAX}")
    return position


def _check_time(time_ms: int) -> int:
    time_ms = int(time_ms)
    if not 0 <= time_ms <= MOVE_TIME_MAX_MS:
        raise ProtocolError(f"move time {time_ms} ms outside 0..{MOVE_TIME_MAX_MS}")
    return time_ms


def move_time_write(servo_id: int, position: int, time_ms: int) -> Packet:
    """Move now to ``position`` (counts) over ``time_ms``."""
    return Packet(
        servo_id, Command.MOVE_TIME_WRITE, u16(_check_position(position)) + u16(_check_time(time_ms))
    )


def move_time_wait_write(servo_id: int, position: int, time_ms: int) -> Packet:
    """Store a move that starts on the next MOVE_START (synchronised frames)."""
    return Packet(
        servo_id, Command.MOVE_TIME_WAIT_WRITE, u16(_check_position(position)) + u16(_check_time(time_ms))
    )


def move_start(servo_id: int = BROADCAST_ID) -> Packet:
    """Start the stored moves (broadcast by default, so every servo starts together)."""
    return Packet(servo_id, Command.MOVE_START)


def load_or_unload_write(servo_id: int, load: bool) -> Packet:
    """Torque on (load) or off (unload, the servo goes limp)."""
    return Packet(servo_id, Command.LOAD_OR_UNLOAD_WRITE, bytes((1 if load else 0,)))


def read_request(servo_id: int, command: Command) -> Packet:
    """A read request (no parameters) for one of the commands in REPLY_PARAMS."""
    if command not in REPLY_PARAMS:
        raise ProtocolError(f"{Command(command).name} is not a read command")
    return Packet(servo_id, command)


def parse_reply(command: Command, params: bytes) -> int:
    """The value a servo's reply carries: position (signed counts), voltage (mV), temperature (C), id, load."""
    if len(params) != REPLY_PARAMS[command]:
        raise ProtocolError(
            f"{command.name} reply has {len(params)} parameter bytes, not {REPLY_PARAMS[command]}"
        )
    if command == Command.POS_READ:
        # the position is signed: a servo pushed past its end stop reads slightly negative
        return int.from_bytes(params, "little", signed=True)
    if command == Command.MOVE_TIME_READ:
        return int.from_bytes(params[:2], "little")
    return int.from_bytes(params, "little")


@dataclass
class PacketReader:
    """Turns a byte stream, fed in arbitrary pieces, into packets.

    It resynchronises on the 55 55 header: a candidate frame with an impossible length or a bad
    checksum costs one byte and the scan goes on, so a real packet right after garbage is still found.
    """

    buffer: bytearray = field(default_factory=bytearray)
    bad_checksums: int = 0
    discarded: int = 0
    # id and command bytes of the last frame rejected for its checksum (to name the servo in errors)
    last_rejected: tuple[int, int] | None = None

    def feed(self, data: bytes) -> list[Packet]:
        """Add received bytes and return every complete valid packet now in the buffer."""
        self.buffer += data
        out: list[Packet] = []
        buf = self.buffer
        while True:
            start = buf.find(HEADER)
            if start < 0:
                # keep a trailing 0x55: it may be the first half of a header split across reads
                keep = 1 if buf[-1:] == HEADER[:1] else 0
                self.discarded += len(buf) - keep
                del buf[: len(buf) - keep]
                break
            if start:
                self.discarded += start
                del buf[:start]
            if len(buf) < 4:
                break
            servo_id, length = buf[2], buf[3]
            if servo_id > BROADCAST_ID or not MIN_LENGTH <= length <= MAX_LENGTH:
                self._drop_one()
                continue
            size = 3 + length
            if len(buf) < size:
                break
            body = bytes(buf[2 : size - 1])
            if buf[size - 1] != checksum(body):
                self.bad_checksums += 1
                self.last_rejected = (servo_id, buf[4])
                self._drop_one()
                continue
            out.append(Packet(servo_id, body[2], body[3:]))
            del buf[:size]
        return out

    def _drop_one(self) -> None:
        self.discarded += 1
        del self.buffer[:1]

    def clear(self) -> None:
        """Forget buffered bytes (before a new request, so stale replies are never matched)."""
        self.buffer.clear()
        self.last_rejected = None
