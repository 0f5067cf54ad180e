"""Servo buses: the simulated chain, pyserial on loop:// and on a pseudo-terminal, and fault reporting."""

from __future__ import annotations

import pytest

from selfexp.hardware import protocol as P
from selfexp.hardware.bus import SerialBus, SimulatedBus
from selfexp.hardware.errors import BusError
from selfexp.hardware.protocol import BROADCAST_ID, Command
from selfexp.hardware.sim import PtyServoChain, ServoChain, VirtualServo


def chain(**kwargs) -> ServoChain:
    return ServoChain.from_positions({1: 400, 2: 500, 3: 600}, **kwargs)


def test_simulated_bus_reads_every_value():
    c = chain()
    c.servos[2].vin_mv, c.servos[2].temp_c = 7400, 45
    bus = SimulatedBus(c)
    assert bus.read_positions([1, 2, 3]) == {1: 400, 2: 500, 3: 600}
    assert bus.read_voltage(2) == pytest.approx(7.4)
    assert bus.read_temperature(2) == 45
    assert bus.read_torque(2) is False
    bus.set_torque([2], True)
    assert bus.read_torque(2) is True


def test_broadcast_id_read_answers_only_when_one_servo_is_on_the_bus():
    assert SimulatedBus(ServoChain.from_positions({7: 500})).read_id() == 7
    with pytest.raises(BusError, match="no answer to ID_READ"):
        SimulatedBus(chain()).read_id()


def test_wait_write_moves_only_on_move_start():
    now = [0.0]
    c = chain(clock=lambda: now[0])
    bus = SimulatedBus(c)
    bus.send([P.move_time_wait_write(1, 450, 100)])
    now[0] = 1.0
    assert bus.read_position(1) == 400
    bus.send([P.move_start()])
    now[0] = 1.05
    assert 400 < bus.read_position(1) < 450  # on its way, lagging the interpolated setpoint
    now[0] = 2.0
    assert bus.read_position(1) == 450


def test_sync_move_is_wait_writes_and_one_broadcast_start():
    c = chain()
    SimulatedBus(c).sync_move({1: 410, 2: 490, 3: 610}, 20)
    got = c.packets()
    assert [p.command for p in got] == [Command.MOVE_TIME_WAIT_WRITE] * 3 + [Command.MOVE_START]
    assert got[-1].servo_id == BROADCAST_ID
    assert [int.from_bytes(p.params[:2], "little") for p in got[:3]] == [410, 490, 610]


def test_virtual_servo_respects_top_speed():
    servo = VirtualServo(1, 0.0, max_speed=1000.0)
    servo.move(0.0, 1000, 0)
    assert servo.advance(0.5) == pytest.approx(500.0, abs=1.0)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("silent", "servo 3: no answer to POS_READ within 20 ms"),
        ("bad_checksum", "servo 3: answered POS_READ with a bad checksum"),
        ("wrong_id", "servo 3: the reply to POS_READ came from id 4"),
    ],
)
def test_faults_name_the_servo(fault, message):
    c = chain()
    c.inject(3, fault)
    bus = SimulatedBus(c, timeout_s=0.02, retries=1)
    assert bus.read_position(1) == 400
    with pytest.raises(BusError, match=message) as err:
        bus.read_position(3)
    assert err.value.servo_id == 3
    # the retry was sent too
    assert len([p for p in c.packets(Command.POS_READ) if p.servo_id == 3]) == 2


def test_fault_after_some_packets():
    c = chain()
    c.inject(2, "silent", after=2)
    bus = SimulatedBus(c, timeout_s=0.01, retries=0)
    bus.read_position(2)
    bus.read_position(2)
    with pytest.raises(BusError, match="servo 2"):
        bus.read_position(2)


def test_torque_off_addresses_each_servo_and_broadcasts():
    c = chain()
    SimulatedBus(c).torque_off([1, 2, 3])
    unloads = c.packets(Command.LOAD_OR_UNLOAD_WRITE)
    assert [(p.servo_id, p.params) for p in unloads] == [
        (1, b"\0"),
        (2, b"\0"),
        (3, b"\0"),
        (BROADCAST_ID, b"\0"),
    ]


def test_serial_loopback_echo_is_not_taken_for_a_reply():
    # loop:// returns every byte we write, like a half-duplex adapter that echoes
    bus = SerialBus("loop://", timeout_s=0.02, retries=0)
    try:
        with pytest.raises(BusError, match="servo 1: no answer to POS_READ"):
            bus.read_position(1)
        bus.move(1, 500, 1000)
        assert bus.serial.read(10) == bytes.fromhex("55 55 01 07 01 F4 01 E8 03 16")
    finally:
        bus.close()


def test_serial_bus_on_a_pseudo_terminal():
    c = chain()
    with PtyServoChain(c) as pty:
        bus = SerialBus(pty.port, timeout_s=0.2)
        try:
            assert bus.read_positions([1, 2, 3]) == {1: 400, 2: 500, 3: 600}
            bus.sync_move({1: 420, 2: 500, 3: 600}, 0)
            assert abs(bus.read_position(1) - 420) <= 20
            assert bus.read_voltage(1) == pytest.approx(11.8)
        finally:
            bus.close()
    assert [p.command for p in c.packets()][:3] == [Command.POS_READ] * 3


def test_unopenable_port_is_a_clear_error():
    with pytest.raises(BusError, match="cannot open servo bus '/dev/does-not-exist'"):
        SerialBus("/dev/does-not-exist")
