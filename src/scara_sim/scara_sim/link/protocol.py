"""The PC <-> I/O-board link protocol, version 1 (pure encode / decode, no I/O).

Framing
    Each frame is COBS-encoded and ends with one 0x00 byte, so a receiver resynchronises at the next
    0x00 after any garbage.  Decoded, a frame is

        version u8 | type u8 | seq u16 | body ... | crc u16

    little-endian; crc is CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over everything before it.

Messages (body layouts)
    HELLO         PC -> board   major u8, minor u8                         ask for the board's identity
    HELLO_REPLY   board -> PC   major u8, minor u8, rate_hz u16,           identity and configuration
                                counts_per_rev 2 x u32
    COMMAND       PC -> board   dac 2 x i16, flags u8                      DAC set-points; flags bit 0 =
                                                                           enable (0: outputs held at 0 V)
    STATUS        board -> PC   counter 2 x u32, velocity 2 x i32,         quadrature counters (wrap at
                                board_time_us u32, faults u16,             2^32), velocities [counts/s],
                                last_command_seq u16, applied_dac 2 x i16   board clock [us, wraps], fault
                                                                           bits, the last command applied,
                                                                           and the DAC values it applied

DAC values are signed 16-bit: +-32767 is +-10 V full scale.  Sequence numbers wrap at 2^16.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Iterator

__all__ = [
    'PROTOCOL_VERSION', 'DAC_FULL_SCALE', 'Hello', 'HelloReply', 'Command', 'Status', 'FrameDecoder',
    'ProtocolError', 'encode', 'decode_frame', 'crc16', 'cobs_encode', 'cobs_decode', 'FAULT_BITS',
    'volts_to_dac', 'dac_to_volts',
]

PROTOCOL_VERSION = (1, 0)
DAC_FULL_SCALE = 32767          # counts for +10 V
MAX_FRAME = 256                 # bytes of a decoded frame; longer ones are rejected

# Board fault bits (STATUS.faults).
FAULT_BITS = {
    0x0001: 'watchdog',          # the board's own: no command for too long (outputs to 0 V)
    0x0002: 'drive_fault',
    0x0004: 'encoder_fault',
    0x0008: 'overcurrent',
}

_T_HELLO, _T_HELLO_REPLY, _T_COMMAND, _T_STATUS = 1, 2, 3, 4
_HEADER = struct.Struct('<BBH')
_BODIES = {
    _T_HELLO: struct.Struct('<BB'),
    _T_HELLO_REPLY: struct.Struct('<BBHII'),
    _T_COMMAND: struct.Struct('<hhB'),
    _T_STATUS: struct.Struct('<IIiiIHHhh'),
}


class ProtocolError(ValueError):
    """A frame that cannot be used: bad COBS, CRC mismatch, unknown version or type, bad length."""


@dataclass(frozen=True)
class Hello:
    seq: int
    major: int = PROTOCOL_VERSION[0]
    minor: int = PROTOCOL_VERSION[1]


@dataclass(frozen=True)
class HelloReply:
    seq: int
    major: int
    minor: int
    rate_hz: int
    counts_per_rev: tuple[int, int]


@dataclass(frozen=True)
class Command:
    seq: int
    dac: tuple[int, int]
    enable: bool


@dataclass(frozen=True)
class Status:
    seq: int
    counter: tuple[int, int]        # raw u32 quadrature counts
    velocity: tuple[int, int]       # counts/s
    board_time_us: int
    faults: int
    last_command_seq: int
    applied_dac: tuple[int, int]


# ---- primitives -----------------------------------------------------------------------------------

def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return table


_CRC_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (check value of b'123456789' is 0x29B1)."""
    crc = 0xFFFF
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]
    return crc


def cobs_encode(data: bytes) -> bytes:
    out = bytearray()
    block = bytearray()
    for b in data:
        if b == 0:
            out.append(len(block) + 1)
            out += block
            block.clear()
        else:
            block.append(b)
            if len(block) == 254:
                out.append(255)
                out += block
                block.clear()
    out.append(len(block) + 1)
    out += block
    return bytes(out)


def cobs_decode(data: bytes) -> bytes:
    out = bytearray()
    i, n = 0, len(data)
    while i < n:
        code = data[i]
        if code == 0:
            raise ProtocolError('COBS: zero byte inside a frame')
        i += 1
        end = i + code - 1
        if end > n:
            raise ProtocolError('COBS: block runs past the end of the frame')
        block = data[i:end]
        if 0 in block:
            raise ProtocolError('COBS: zero byte inside a frame')
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)      # every block but the last (and but full 254-byte ones) ends in a zero
    return bytes(out)


def volts_to_dac(volts: float) -> int:
    """-10 .. 10 V to the signed DAC value (clamped)."""
    v = max(-10.0, min(10.0, volts))
    return int(round(v / 10.0 * DAC_FULL_SCALE))


def dac_to_volts(dac: int) -> float:
    return dac * 10.0 / DAC_FULL_SCALE


# ---- messages -----------------------------------------------------------------------------------------

def encode(msg: Hello | HelloReply | Command | Status) -> bytes:
    """The wire bytes of a message: COBS(frame) + 0x00."""
    if isinstance(msg, Hello):
        mtype, body = _T_HELLO, _BODIES[_T_HELLO].pack(msg.major, msg.minor)
    elif isinstance(msg, HelloReply):
        mtype, body = _T_HELLO_REPLY, _BODIES[_T_HELLO_REPLY].pack(msg.major, msg.minor, msg.rate_hz,
                                                                   *msg.counts_per_rev)
    elif isinstance(msg, Command):
        mtype, body = _T_COMMAND, _BODIES[_T_COMMAND].pack(*msg.dac, 1 if msg.enable else 0)
    elif isinstance(msg, Status):
        mtype, body = _T_STATUS, _BODIES[_T_STATUS].pack(*msg.counter, *msg.velocity, msg.board_time_us,
                                                         msg.faults, msg.last_command_seq, *msg.applied_dac)
    else:
        raise TypeError(f'cannot encode {type(msg).__name__}')
    frame = _HEADER.pack(PROTOCOL_VERSION[0], mtype, msg.seq & 0xFFFF) + body
    frame += struct.pack('<H', crc16(frame))
    return cobs_encode(frame) + b'\x00'


def decode_frame(encoded: bytes):
    """One message from the bytes between two 0x00 delimiters (ProtocolError when unusable)."""
    frame = cobs_decode(encoded)
    if len(frame) < _HEADER.size + 2:
        raise ProtocolError(f'frame too short ({len(frame)} bytes)')
    if len(frame) > MAX_FRAME:
        raise ProtocolError(f'frame too long ({len(frame)} bytes)')
    (crc,) = struct.unpack_from('<H', frame, len(frame) - 2)
    if crc16(frame[:-2]) != crc:
        raise ProtocolError('CRC mismatch')
    version, mtype, seq = _HEADER.unpack_from(frame)
    if version != PROTOCOL_VERSION[0]:
        raise ProtocolError(f'protocol version {version}, this side speaks {PROTOCOL_VERSION[0]}')
    body_struct = _BODIES.get(mtype)
    if body_struct is None:
        raise ProtocolError(f'unknown message type {mtype}')
    body = frame[_HEADER.size:-2]
    if len(body) != body_struct.size:
        raise ProtocolError(f'message type {mtype}: body of {len(body)} bytes, expected {body_struct.size}')
    f = body_struct.unpack(body)
    if mtype == _T_HELLO:
        return Hello(seq, f[0], f[1])
    if mtype == _T_HELLO_REPLY:
        return HelloReply(seq, f[0], f[1], f[2], (f[3], f[4]))
    if mtype == _T_COMMAND:
        return Command(seq, (f[0], f[1]), bool(f[2] & 1))
    return Status(seq, (f[0], f[1]), (f[2], f[3]), f[4], f[5], f[6], (f[7], f[8]))


class FrameDecoder:
    """Streaming decoder: feed bytes as they arrive, get messages; bad frames are counted, skipped,
    and the decoder resynchronises at the next 0x00."""

    def __init__(self) -> None:
        self._buf = bytearray()
        self.good = 0
        self.bad = 0
        self.last_error = ''

    def feed(self, data: bytes) -> Iterator:
        self._buf += data
        while True:
            end = self._buf.find(0)
            if end < 0:
                if len(self._buf) > 4 * MAX_FRAME:      # garbage without delimiters: drop it
                    self._buf.clear()
                    self.bad += 1
                    self.last_error = 'no frame delimiter in the incoming bytes'
                return
            chunk = bytes(self._buf[:end])
            del self._buf[:end + 1]
            if not chunk:
                continue                                # delimiter run (idle line)
            try:
                msg = decode_frame(chunk)
            except ProtocolError as exc:
                self.bad += 1
                self.last_error = str(exc)
                continue
            self.good += 1
            yield msg
