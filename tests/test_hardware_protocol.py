"""Bus-servo packets: golden bytes, round trips, and a reader that survives noise and split reads."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from selfexp.hardware import protocol as P
from selfexp.hardware.errors import ProtocolError
from selfexp.hardware.protocol import BROADCAST_ID, Command, Packet, PacketReader


def hexbytes(s: str) -> bytes:
    return bytes.fromhex(s)


@pytest.mark.parametrize(
    ("packet", "wire"),
    [
        (P.move_time_write(1, 500, 1000), "55 55 01 07 01 F4 01 E8 03 16"),
        (P.move_time_write(16, 500, 1000), "55 55 10 07 01 F4 01 E8 03 07"),
        (P.read_request(1, Command.POS_READ), "55 55 01 03 1C DF"),
        (P.load_or_unload_write(BROADCAST_ID, False), "55 55 FE 04 1F 00 DE"),
        (P.move_start(), "55 55 FE 03 0B F3"),
        (P.move_time_wait_write(1, 500, 1000), "55 55 01 07 07 F4 01 E8 03 10"),
        (P.load_or_unload_write(1, True), "55 55 01 04 1F 01 DA"),
    ],
)
def test_golden_packets(packet, wire):
    assert P.encode(packet) == hexbytes(wire)
    assert P.decode(hexbytes(wire)) == packet


def test_checksum_is_inverted_low_byte_of_sum():
    body = hexbytes("01 07 01 F4 01 E8 03")
    assert P.checksum(body) == 255 - (sum(body) % 256) == 0x16


@pytest.mark.parametrize(
    ("command", "params", "value"),
    [
        (Command.POS_READ, hexbytes("F4 01"), 500),
        (Command.POS_READ, hexbytes("F6 FF"), -10),  # signed: pushed past the end stop
        (Command.VIN_READ, hexbytes("18 2E"), 11800),
        (Command.TEMP_READ, bytes([41]), 41),
        (Command.ID_READ, bytes([7]), 7),
    ],
)
def test_parse_reply(command, params, value):
    assert P.parse_reply(command, params) == value


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: P.move_time_write(1, 1001, 100), "position 1001"),
        (lambda: P.move_time_write(1, -1, 100), "position -1"),
        (lambda: P.move_time_write(1, 500, 30001), "move time 30001"),
        (lambda: Packet(255, 1), "servo id 255"),
        (lambda: Packet(1, 1, bytes(8)), "8 parameter bytes"),
        (lambda: P.read_request(1, Command.MOVE_TIME_WRITE), "not a read command"),
        (lambda: P.decode(hexbytes("55 55 01 03 1C DE")), "bad checksum DE"),
        (lambda: P.decode(hexbytes("55 55 01 04 1C DF")), "length byte 4"),
        (lambda: P.decode(hexbytes("AA 55 01 03 1C DF")), "no 55 55 header"),
        (lambda: P.parse_reply(Command.POS_READ, b"\x01"), "1 parameter bytes, not 2"),
    ],
)
def test_errors_say_what_is_wrong(make, match):
    with pytest.raises(ProtocolError, match=match):
        make()


packets = st.builds(
    Packet,
    servo_id=st.integers(0, BROADCAST_ID),
    command=st.integers(0, 255),
    params=st.binary(max_size=P.MAX_PARAMS),
)


@given(packets)
def test_decode_encode_roundtrip(packet):
    assert P.decode(P.encode(packet)) == packet


@given(packets)
def test_a_flipped_checksum_is_rejected(packet):
    raw = bytearray(P.encode(packet))
    raw[-1] ^= 0x01
    with pytest.raises(ProtocolError, match="bad checksum"):
        P.decode(bytes(raw))
    assert PacketReader().feed(bytes(raw)) == []


def chunked(data: bytes, cuts: list[int]) -> list[bytes]:
    points = sorted({c % (len(data) + 1) for c in cuts})
    edges = [0, *points, len(data)]
    return [data[a:b] for a, b in zip(edges, edges[1:], strict=False)]


# noise without 0x55 cannot start a header, so every real packet must come through unchanged
quiet_noise = st.binary(max_size=12).map(lambda b: bytes(x for x in b if x != 0x55))


@settings(max_examples=300)
@given(st.lists(st.tuples(quiet_noise, packets), max_size=8), quiet_noise, st.lists(st.integers(0, 10_000)))
def test_reader_recovers_every_packet_through_noise_and_split_reads(items, tail, cuts):
    stream = b"".join(noise + P.encode(p) for noise, p in items) + tail
    reader = PacketReader()
    got = [p for piece in chunked(stream, cuts) for p in reader.feed(piece)]
    assert got == [p for _, p in items]


@settings(max_examples=300)
@given(st.binary(max_size=200), st.lists(st.integers(0, 10_000)))
def test_reader_on_arbitrary_bytes_is_split_invariant_and_only_yields_valid_frames(stream, cuts):
    whole = PacketReader().feed(stream)
    reader = PacketReader()
    pieces = [p for piece in chunked(stream, cuts) for p in reader.feed(piece)]
    assert pieces == whole
    for p in whole:
        assert P.encode(p) in stream


@pytest.mark.parametrize(
    "glitch",
    [
        "55 55 01 07 01 F4",  # a move cut short
        "55 55 55 55 01",  # repeated headers
        "55 55 01 FF",  # impossible length
        "55 55 01 03 1C 00",  # bad checksum
        "55",  # half a header
    ],
)
def test_reader_resyncs_after_a_glitch(glitch):
    packet = Packet(2, Command.POS_READ, b"\xf4\x01")
    reader = PacketReader()
    stream = hexbytes(glitch) + P.encode(packet) + P.encode(packet)
    assert packet in reader.feed(stream)


def test_reader_counts_bad_checksums_and_names_the_sender():
    bad = bytearray(P.encode(Packet(3, Command.POS_READ, b"\xf4\x01")))
    bad[-1] ^= 0xFF
    reader = PacketReader()
    good = P.encode(Packet(4, Command.POS_READ, b"\x00\x02"))
    assert reader.feed(bytes(bad) + good) == [Packet(4, Command.POS_READ, b"\x00\x02")]
    assert reader.bad_checksums == 1 and reader.last_rejected == (3, Command.POS_READ)


def test_header_split_across_reads():
    wire = P.encode(P.read_request(1, Command.POS_READ))
    reader = PacketReader()
    assert reader.feed(b"\x00" + wire[:1]) == []
    assert reader.feed(wire[1:]) == [P.read_request(1, Command.POS_READ)]
