"""The link protocol (pure): framing, CRC, round trips, corruption, resynchronisation, counters."""

import math

import pytest

from scara_sim.link.counters import CounterUnwrapper, counts_to_u32
from scara_sim.link.protocol import (
    DAC_FULL_SCALE,
    Command,
    FrameDecoder,
    Hello,
    HelloReply,
    ProtocolError,
    Status,
    cobs_decode,
    cobs_encode,
    crc16,
    dac_to_volts,
    decode_frame,
    encode,
    volts_to_dac,
)

MESSAGES = [
    Hello(1),
    HelloReply(2, 1, 0, 200, (38400, 25600)),
    Command(65535, (32767, -32767), True),
    Command(0, (0, 0), False),
    Status(7, (0xFFFFFFFF, 0), (-123456, 987654), 0xFFFFFFFF, 0x0001, 65535, (-32767, 100)),
    Status(8, (0, 12800), (0, 0), 0, 0, 0, (0, 0)),
]


def test_crc_check_value():
    assert crc16(b'123456789') == 0x29B1


@pytest.mark.parametrize('data', [b'', b'\x00', b'\x00\x00', b'\x11\x00\x22', bytes(range(256)),
                                  b'\xff' * 253, b'\xff' * 254, b'\xff' * 255, b'\x01' * 600])
def test_cobs_round_trip(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert cobs_decode(enc) == data


@pytest.mark.parametrize('msg', MESSAGES)
def test_round_trip(msg):
    wire = encode(msg)
    assert wire.endswith(b'\x00') and wire.count(0) == 1
    assert decode_frame(wire[:-1]) == msg


@pytest.mark.parametrize('msg', MESSAGES)
def test_every_single_bit_corruption_is_rejected(msg):
    wire = encode(msg)[:-1]
    for i in range(len(wire)):
        for bit in range(8):
            bad = bytearray(wire)
            bad[i] ^= 1 << bit
            decoder = FrameDecoder()
            # A flip may break the COBS code, the CRC, or create a 0x00 that splits the frame in two:
            # either way nothing may come out, and the loss is counted.
            got = list(decoder.feed(bytes(bad) + b'\x00'))
            assert got == [], (i, bit, got)
            assert decoder.bad >= 1, (i, bit)


def test_truncated_and_concatenated_frames():
    wire = b''.join(encode(m) for m in MESSAGES)
    decoder = FrameDecoder()
    assert list(decoder.feed(wire)) == MESSAGES                 # concatenated
    assert decoder.good == len(MESSAGES) and decoder.bad == 0
    one = encode(MESSAGES[4])
    decoder = FrameDecoder()
    assert list(decoder.feed(one[:10])) == []                   # truncated: waits for the rest
    assert list(decoder.feed(one[10:])) == [MESSAGES[4]]
    decoder = FrameDecoder()
    assert list(decoder.feed(one[:-5] + b'\x00')) == []         # cut short then delimited: rejected
    assert decoder.bad == 1 and decoder.last_error


def test_resynchronisation_after_garbage():
    decoder = FrameDecoder()
    garbage = bytes([0x13, 0x37, 0x42, 0x99, 0x00, 0x05, 0x01, 0x02, 0x00])
    msgs = list(decoder.feed(garbage + encode(MESSAGES[2]) + b'\xde\xad' + encode(MESSAGES[4])))
    # the bytes before each 0x00 are discarded frames; the next valid frame is found again
    assert MESSAGES[2] in msgs
    assert decoder.bad >= 2
    decoder = FrameDecoder()
    assert list(decoder.feed(bytes([0x7F]) * 5000)) == [] and decoder.bad == 1   # no delimiter at all
    assert list(decoder.feed(encode(MESSAGES[0]))) == [MESSAGES[0]]


def test_unknown_version_and_type_are_errors():
    import struct
    frame = struct.pack('<BBH', 9, 3, 1) + struct.pack('<hhB', 0, 0, 0)
    frame += struct.pack('<H', crc16(frame))
    with pytest.raises(ProtocolError, match='protocol version 9'):
        decode_frame(cobs_encode(frame))
    frame = struct.pack('<BBH', 1, 42, 1)
    frame += struct.pack('<H', crc16(frame))
    with pytest.raises(ProtocolError, match='unknown message type 42'):
        decode_frame(cobs_encode(frame))


def test_dac_scaling():
    assert volts_to_dac(10.0) == DAC_FULL_SCALE and volts_to_dac(-12.0) == -DAC_FULL_SCALE
    assert dac_to_volts(volts_to_dac(3.3)) == pytest.approx(3.3, abs=1e-3)


def test_counter_wrap_around():
    c = CounterUnwrapper(38400)
    start = 2 ** 32 - 100
    assert c.update(start) == pytest.approx(-100 * 2 * math.pi / 38400)
    assert c.update(counts_to_u32(start + 250)) == pytest.approx(150 * 2 * math.pi / 38400)   # wrapped
    assert c.update(counts_to_u32(start - 50)) == pytest.approx(-150 * 2 * math.pi / 38400)   # and back
    flipped = CounterUnwrapper(25600, sign=-1, offset=0.5)
    assert flipped.update(12800) == pytest.approx(-math.pi + 0.5)
    assert flipped.velocity(25600) == pytest.approx(-2 * math.pi)
    c.reset()
    assert c.update(0) == 0.0


def test_board_clock_keeps_the_board_intervals():
    from scara_sim.link.counters import BoardClock
    clock = BoardClock()
    # Statuses every 5000 us on the board, received with jitter (and one very late).
    arrivals = [(0, 1_000_300), (5000, 1_006_100), (10000, 1_010_400), (15000, 1_019_900)]
    stamps = [clock.stamp_ns(b, t * 1000) for b, t in arrivals]
    assert [b - a for a, b in zip(stamps, stamps[1:])] == [5_000_000] * 3
    # A status that arrives earlier than the offset allows re-anchors the mapping (never in the future).
    s = clock.stamp_ns(20000, 1_020_250 * 1000)
    assert s <= 1_020_250 * 1000
    wrap = BoardClock()
    a = wrap.stamp_ns(2 ** 32 - 2500, 10 ** 9)
    b = wrap.stamp_ns(2500, 10 ** 9 + 5_000_000)          # the u32 us counter wrapped
    assert b - a == 5_000_000
