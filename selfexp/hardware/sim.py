"""A chain of virtual bus servos that answers the real protocol bytes, for tests and dry runs.

`ServoChain.handle(data)` takes bytes as a servo bus would carry them and returns the bytes the
servos would answer; `SimulatedBus` talks to it in-process and `serve_pty` puts it on the far side of
a pseudo-terminal so the real pyserial path can be exercised. Faults can be injected per servo.

Run ``python -m selfexp.hardware.sim`` to get a pseudo-terminal with a simulated robot behind it.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import select
import threading
import time
import tty
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from selfexp.hardware import protocol as P
from selfexp.hardware.protocol import BROADCAST_ID, Command, Packet, PacketReader

if TYPE_CHECKING:
    from selfexp.hardware.calibration import Calibration

FAULTS = ("silent", "bad_checksum", "wrong_id")


@dataclass
class VirtualServo:
    """One servo: its setpoint runs linearly to the target over the move time, and the horn follows the
    setpoint with a first-order lag and a top speed (integrated lazily whenever the servo is asked)."""

    servo_id: int
    position: float = 500.0
    # HTD-45H class speed: about 0.2 s per 60 degrees, i.e. ~1250 counts/s
    max_speed: float = 1250.0
    # time constant of the position loop (s)
    lag_s: float = 0.03
    vin_mv: int = 11800
    temp_c: int = 32
    loaded: bool = False
    _from: float = 500.0
    _target: float = 500.0
    _t0: float = 0.0
    _duration: float = 0.0
    _t_last: float | None = None
    _pending: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        self._from = self._target = self.position

    def setpoint(self, t: float) -> float:
        """The servo's internal interpolated target at time ``t``."""
        if self._duration <= 0 or t >= self._t0 + self._duration:
            return self._target
        return self._from + (self._target - self._from) * max(0.0, (t - self._t0) / self._duration)

    def advance(self, now: float) -> float:
        """Integrate the horn's motion up to ``now`` (seconds on the chain's clock); returns the position."""
        t = now if self._t_last is None else max(self._t_last, now - 1.0)
        while self.loaded and t < now:
            h = min(0.001, now - t)
            t += h
            step = (self.setpoint(t) - self.position) * (1.0 - math.exp(-h / self.lag_s))
            cap = self.max_speed * h
            self.position += min(cap, max(-cap, step))
        self._t_last = now
        return self.position

    def move(self, now: float, target: int, time_ms: int) -> None:
        """Start a move from where the horn is (a move command also switches the torque on)."""
        self._from = self.advance(now)
        self._target, self._t0, self._duration = float(target), now, time_ms / 1000.0
        self.loaded = True

    def unload(self, now: float) -> None:
        """Torque off: the servo goes limp where it is."""
        self.advance(now)
        self.loaded = False
        self._from = self._target = self.position
        self._duration = 0.0


@dataclass
class ServoChain:
    """Virtual servos on one bus; records every packet it receives (with its time) for tests."""

    servos: dict[int, VirtualServo]
    clock: Callable[[], float] = time.monotonic
    received: list[tuple[float, Packet]] = field(default_factory=list)
    # servo id -> (fault, number of packets addressed to it before the fault starts)
    faults: dict[int, tuple[str, int]] = field(default_factory=dict)
    _reader: PacketReader = field(default_factory=PacketReader)
    _addressed: dict[int, int] = field(default_factory=dict)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    @classmethod
    def from_positions(cls, positions: dict[int, int], **kwargs) -> ServoChain:
        """A chain whose servos start at the given positions (servo id -> counts)."""
        return cls({i: VirtualServo(i, float(p)) for i, p in positions.items()}, **kwargs)

    def inject(self, servo_id: int, fault: str, after: int = 0) -> None:
        """Make a servo fail (`silent`, `bad_checksum`, `wrong_id`) after ``after`` more packets to it."""
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; choose one of {', '.join(FAULTS)}")
        self.faults[servo_id] = (fault, self._addressed.get(servo_id, 0) + after)

    def packets(self, command: Command | None = None) -> list[Packet]:
        """Received packets (optionally of one command), in order."""
        with self._lock:
            return [p for _, p in self.received if command is None or p.command == command]

    def handle(self, data: bytes) -> bytes:
        """Consume bus bytes and return the servos' answers."""
        with self._lock:
            out = bytearray()
            for packet in self._reader.feed(data):
                now = self.clock()
                self.received.append((now, packet))
                out += self._answer(packet, now)
            return bytes(out)

    def _targets(self, servo_id: int) -> Iterable[VirtualServo]:
        if servo_id == BROADCAST_ID:
            return self.servos.values()
        servo = self.servos.get(servo_id)
        return (servo,) if servo is not None else ()

    def _answer(self, packet: Packet, now: float) -> bytes:
        fault = None
        if packet.servo_id != BROADCAST_ID:
            n = self._addressed.get(packet.servo_id, 0)
            self._addressed[packet.servo_id] = n + 1
            name, start = self.faults.get(packet.servo_id, (None, 0))
            fault = name if name is not None and n >= start else None
        cmd = packet.command
        if cmd in (Command.MOVE_TIME_WRITE, Command.MOVE_TIME_WAIT_WRITE):
            position = int.from_bytes(packet.params[:2], "little")
            time_ms = int.from_bytes(packet.params[2:4], "little")
            for servo in self._targets(packet.servo_id):
                if cmd == Command.MOVE_TIME_WRITE:
                    servo.move(now, position, time_ms)
                else:
                    servo._pending = (position, time_ms)
            return b""
        if cmd == Command.MOVE_START:
            for servo in self._targets(packet.servo_id):
                if servo._pending is not None:
                    servo.move(now, *servo._pending)
                    servo._pending = None
            return b""
        if cmd == Command.MOVE_STOP:
            for servo in self._targets(packet.servo_id):
                servo.move(now, round(servo.advance(now)), 0)
            return b""
        if cmd == Command.LOAD_OR_UNLOAD_WRITE:
            for servo in self._targets(packet.servo_id):
                if packet.params[:1] == b"\x00":
                    servo.unload(now)
                else:
                    servo.advance(now)
                    servo.loaded = True
            return b""
        if cmd not in P.REPLY_PARAMS or packet.params:
            return b""
        servos = list(self._targets(packet.servo_id))
        # a broadcast read only gets a clean answer when one servo is on the bus
        if len(servos) != 1 or fault == "silent":
            return b""
        servo = servos[0]
        value = {
            Command.POS_READ: lambda: P.u16(round(servo.advance(now))),
            Command.VIN_READ: lambda: P.u16(servo.vin_mv),
            Command.TEMP_READ: lambda: bytes((servo.temp_c,)),
            Command.ID_READ: lambda: bytes((servo.servo_id,)),
            Command.LOAD_OR_UNLOAD_READ: lambda: bytes((int(servo.loaded),)),
            Command.MOVE_TIME_READ: lambda: (
                P.u16(round(servo._target)) + P.u16(round(servo._duration * 1000))
            ),
        }[Command(cmd)]()
        reply_id = servo.servo_id
        if fault == "wrong_id":
            reply_id = servo.servo_id + 1 if servo.servo_id < P.MAX_SERVO_ID else 0
        raw = bytearray(P.encode(Packet(reply_id, cmd, value)))
        if fault == "bad_checksum":
            raw[-1] ^= 0xFF
        return bytes(raw)


def serve_fd(chain: ServoChain, fd: int, stop: threading.Event) -> None:
    """Answer bus bytes arriving on a file descriptor (a pty master) until ``stop`` is set."""
    while not stop.is_set():
        ready, _, _ = select.select([fd], [], [], 0.02)
        if not ready:
            continue
        try:
            data = os.read(fd, 4096)
        except OSError:
            # EIO: nobody has the slave side open right now; wait for the next client
            time.sleep(0.01)
            continue
        if data:
            reply = chain.handle(data)
            if reply:
                os.write(fd, reply)


@dataclass
class PtyServoChain:
    """A ServoChain behind a pseudo-terminal: point `port=` at `.port` and the chain answers."""

    chain: ServoChain
    master: int = -1
    slave: int = -1
    port: str = ""
    _stop: threading.Event = field(default_factory=threading.Event)
    _thread: threading.Thread | None = None

    def __enter__(self) -> PtyServoChain:
        self.master, self.slave = os.openpty()
        # raw mode: no echo and no line editing, as a serial line; pyserial also sets this on open
        tty.setraw(self.slave)
        self.port = os.ttyname(self.slave)
        self._thread = threading.Thread(
            target=serve_fd, args=(self.chain, self.master, self._stop), daemon=True
        )
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2)
        os.close(self.slave)
        os.close(self.master)


def chain_for_calibration(
    calibration: Calibration, offset_counts: int = 0, seed: int = 0, **kwargs
) -> ServoChain:
    """A chain with one servo per calibrated joint, resting near its neutral count."""
    rng = random.Random(seed)
    return ServoChain.from_positions(
        {s.id: s.neutral + rng.randint(-offset_counts, offset_counts) for s in calibration.servos}, **kwargs
    )


def main(argv: list[str] | None = None) -> None:
    """Serve a simulated robot on a pseudo-terminal and print its path."""
    from selfexp.hardware.calibration import bundled_calibration_path, load_calibration

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calibration", default=str(bundled_calibration_path()))
    parser.add_argument("--offset", type=int, default=20, help="start positions within +-offset of neutral")
    args = parser.parse_args(argv)
    chain = chain_for_calibration(load_calibration(args.calibration), offset_counts=args.offset)
    with PtyServoChain(chain) as pty:
        print(
            f"simulated servo chain on {pty.port}  (play with: python hardware_replay/play.py port={pty.port})"
        )
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            print(f"\nreceived {len(chain.received)} packets")


if __name__ == "__main__":
    main()
