"""Servo buses: a base class speaking the bus-servo commands, over pyserial or a simulated servo chain.

Writes need no reply (the servos never answer them), so a frame of N synchronised moves is one write.
Reads are request/reply per servo; the reply is matched on id, command and parameter count, which also
skips the echo of our own request that some half-duplex adapters put on the receive line.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import serial

from selfexp.hardware import protocol as P
from selfexp.hardware.errors import BusError
from selfexp.hardware.protocol import BROADCAST_ID, Command, Packet, PacketReader
from selfexp.hardware.sim import ServoChain


@dataclass
class BusStats:
    """Traffic counters, for the replay summary."""

    packets_sent: int = 0
    bytes_sent: int = 0
    queries: int = 0
    query_seconds: float = 0.0


class ServoBus(ABC):
    """The bus-servo commands the replay needs, over a byte transport that subclasses provide."""

    def __init__(self, timeout_s: float = 0.05, retries: int = 1):
        if timeout_s <= 0:
            raise ValueError(f"bus timeout must be > 0 s (got {timeout_s})")
        self.timeout_s = timeout_s
        self.retries = max(0, int(retries))
        self.reader = PacketReader()
        self.stats = BusStats()

    @abstractmethod
    def _write(self, data: bytes) -> None:
        """Put bytes on the bus."""

    @abstractmethod
    def _read(self) -> bytes:
        """Bytes received within a short wait (b"" when none came)."""

    def _discard_input(self) -> None:
        self.reader.clear()

    @abstractmethod
    def drain(self) -> None:
        """Wait until written bytes have left (before closing, so a last torque off is not lost)."""

    def close(self) -> None:
        """Release the transport (subclasses close their port; the base drops buffered bytes)."""
        self.reader.clear()

    def __enter__(self) -> ServoBus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def send(self, packets: Iterable[Packet]) -> None:
        """Write packets in one go."""
        packets = list(packets)
        data = b"".join(P.encode(p) for p in packets)
        self._write(data)
        self.stats.packets_sent += len(packets)
        self.stats.bytes_sent += len(data)

    def query(self, servo_id: int, command: Command) -> int:
        """Ask one servo for a value; BusError names the servo when it is silent, garbled or not itself."""
        request = P.read_request(servo_id, command)
        n_params = P.REPLY_PARAMS[command]
        t0 = time.perf_counter()
        problem = ""
        for _ in range(self.retries + 1):
            self._discard_input()
            self.send([request])
            deadline = time.monotonic() + self.timeout_s
            wrong_id = None
            while time.monotonic() < deadline:
                for packet in self.reader.feed(self._read()):
                    if packet.command != command or len(packet.params) != n_params:
                        continue  # our own echo, or traffic that is not this reply
                    if servo_id != BROADCAST_ID and packet.servo_id != servo_id:
                        wrong_id = packet.servo_id
                        continue
                    self.stats.queries += 1
                    self.stats.query_seconds += time.perf_counter() - t0
                    return P.parse_reply(command, packet.params)
            if wrong_id is not None:
                problem = f"servo {servo_id}: the reply to {command.name} came from id {wrong_id}"
            elif self.reader.last_rejected is not None:
                # only this servo was asked, so a garbled frame in the reply window is its answer
                problem = f"servo {servo_id}: answered {command.name} with a bad checksum"
            else:
                problem = (
                    f"servo {servo_id}: no answer to {command.name} within {self.timeout_s * 1000:.0f} ms"
                )
        raise BusError(problem, servo_id)

    def read_position(self, servo_id: int) -> int:
        """Present position in counts (signed)."""
        return self.query(servo_id, Command.POS_READ)

    def read_positions(self, servo_ids: Iterable[int]) -> dict[int, int]:
        """Present positions of several servos (one round trip each)."""
        return {i: self.read_position(i) for i in servo_ids}

    def read_voltage(self, servo_id: int) -> float:
        """Supply voltage in volts."""
        return self.query(servo_id, Command.VIN_READ) / 1000.0

    def read_temperature(self, servo_id: int) -> int:
        """Internal temperature in degrees C."""
        return self.query(servo_id, Command.TEMP_READ)

    def read_id(self, servo_id: int = BROADCAST_ID) -> int:
        """The id a servo reports (broadcast asks the only servo on the bus)."""
        return self.query(servo_id, Command.ID_READ)

    def read_torque(self, servo_id: int) -> bool:
        """Whether the servo's torque is on (loaded)."""
        return bool(self.query(servo_id, Command.LOAD_OR_UNLOAD_READ))

    def move(self, servo_id: int, position: int, time_ms: int) -> None:
        """Move one servo now (MOVE_TIME_WRITE)."""
        self.send([P.move_time_write(servo_id, position, time_ms)])

    def sync_move(self, targets: Mapping[int, int], time_ms: int) -> None:
        """Store a move on every servo and start them together with one broadcast MOVE_START."""
        packets = [P.move_time_wait_write(i, pos, time_ms) for i, pos in targets.items()]
        self.send([*packets, P.move_start()])

    def set_torque(self, servo_ids: Iterable[int], on: bool) -> None:
        """Torque on (load) or off (unload) for each servo."""
        self.send([P.load_or_unload_write(i, on) for i in servo_ids])

    def torque_off(self, servo_ids: Iterable[int]) -> None:
        """Unload every servo, addressed one by one and then by broadcast in case an id is wrong."""
        self.send(
            [
                *(P.load_or_unload_write(i, False) for i in servo_ids),
                P.load_or_unload_write(BROADCAST_ID, False),
            ]
        )
        self.drain()


class SerialBus(ServoBus):
    """A bus on a serial device (`/dev/ttyUSB0`, a pseudo-terminal) or a pyserial URL (`loop://`, `spy://...`)."""

    def __init__(self, port: str, baud: int = 115200, timeout_s: float = 0.05, retries: int = 1):
        super().__init__(timeout_s, retries)
        self.port = port
        try:
            # short read slices so a reply deadline is kept to within a few ms
            self.serial = serial.serial_for_url(
                port, baudrate=baud, timeout=min(timeout_s, 0.005), write_timeout=1.0
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            raise BusError(f"cannot open servo bus {port!r}: {exc}") from None

    def _write(self, data: bytes) -> None:
        try:
            self.serial.write(data)
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"write to {self.port} failed: {exc}") from None

    def _read(self) -> bytes:
        try:
            return self.serial.read(self.serial.in_waiting or 1)
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"read from {self.port} failed: {exc}") from None

    def drain(self) -> None:
        """Block until the OS has sent every written byte (tcdrain)."""
        try:
            self.serial.flush()
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"{self.port}: {exc}") from None

    def _discard_input(self) -> None:
        try:
            self.serial.reset_input_buffer()
        except (serial.SerialException, OSError) as exc:
            raise BusError(f"{self.port}: {exc}") from None
        super()._discard_input()

    def close(self) -> None:
        """Close the port."""
        super().close()
        if self.serial.is_open:
            self.serial.close()


class SimulatedBus(ServoBus):
    """A bus whose far end is an in-process ServoChain, speaking the same bytes as the serial bus."""

    def __init__(self, chain: ServoChain, timeout_s: float = 0.05, retries: int = 1):
        super().__init__(timeout_s, retries)
        self.chain = chain
        self.port = "simulated"
        self._rx = bytearray()

    def _write(self, data: bytes) -> None:
        self._rx += self.chain.handle(data)

    def drain(self) -> None:
        """Nothing to wait for: the chain consumed every byte when it was written."""

    def _read(self) -> bytes:
        if not self._rx:
            time.sleep(0.0005)  # a silent servo: let the deadline pass without spinning hot
            return b""
        data = bytes(self._rx)
        self._rx.clear()
        return data

    def _discard_input(self) -> None:
        self._rx.clear()
        super()._discard_input()
