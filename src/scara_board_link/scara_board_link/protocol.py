"""
The PC <-> I/O-board link protocol, version 3 (pure encode / decode and session logic, no I/O).

An authenticated session (HMAC-SHA256, strictly increasing 64-bit sequence numbers, one frame per
datagram, the peer pinned), a stateless address check before any handshake state (a cookie, as
DTLS's HelloVerifyRequest and WireGuard's cookie reply), answers to unproven addresses never
larger than what they answer and rate-limited, and one owner per arm with an explicit take-over.
(Why versions 1 and 2 were replaced: docs/decisions.md, 11.)

Framing
    Each frame is COBS-encoded and ends with one 0x00 byte.  Over UDP a datagram carries exactly
    one frame and is decoded on its own (nobody else's bytes can break it); over a serial line the
    receiver resynchronises at the next 0x00 after any garbage.  Decoded, a frame is

        version u8 (= 3) | type u8 | session u32 | seq u64 | body ... | mac 16 bytes

    little-endian.  ``mac`` is HMAC-SHA256 truncated to 16 bytes over

        direction u8 | version | type | session | seq | body

    with ``direction`` 1 for PC -> board and 2 for board -> PC (a frame reflected back to its
    sender fails), keyed with the arm's secret (HELLO, COOKIE, BUSY, HELLO_REPLY) or with the
    session key (COMMAND, STATUS, CLOSED).  The MAC also catches every transmission error.

Handshake (nonces from both sides, the PC's address proven first)
    PC -> board  HELLO        session 0; body: major u8, minor u8, flags u8 (bit 0: take over),
                              nonce_pc 16 bytes, instance 8 bytes (random per bridge process),
                              cookie 16 bytes (zero in the first HELLO), 5 bytes of padding
    board -> PC  COOKIE       session 0; body: nonce_pc 16 bytes (echoed), cookie 16 bytes
    PC -> board  HELLO        the same nonce, now with the cookie
    board -> PC  HELLO_REPLY  session = a new random id; body: major u8, minor u8, rate_hz u16,
                              counts_per_rev 2 x u32, nonce_pc 16 bytes (echoed),
                              nonce_board 16 bytes
              or BUSY         session 0; body: nonce_pc 16 bytes, retry_after_ms u32
    session key = HMAC-SHA256(secret, "vsfuzzy-link-v2" | nonce_pc | nonce_board | session u32)

    The cookie is HMAC-SHA256(board's boot secret, period u64 | PC address | nonce_pc), truncated;
    it is valid in its period of ``COOKIE_PERIOD`` s and the next, and costs the board no state.
    Only a HELLO with a valid cookie for its source address creates a pending handshake.  So a
    replayed HELLO from an address that is not the bridge's gets a COOKIE and nothing else; the
    HELLO (80 bytes on the wire) is larger than every answer (COOKIE 64, BUSY 52, HELLO_REPLY
    76), so the board never amplifies; and answers to unproven addresses are rate-limited:
    ``FRESH_RATE`` a second for HELLOs whose nonce the board has not seen before, ``REPEAT_RATE``
    for the rest (replays).  A replay cannot starve the real bridge: each of its HELLOs has a
    fresh nonce, and nobody without the key can make one; a datagram seen again as a replay is
    dropped unread (no MAC computed), so a flood of copies costs the board a look-up each.  A HELLO
    with a valid cookie whose
    handshake is pending gets its reply again; one whose session was opened is a replay.

    The PC accepts only a COOKIE, BUSY or HELLO_REPLY that echoes the nonce of one of its last
    ``HANDSHAKE_WINDOW`` (4) HELLOs of this attempt (a recorded one is useless).  The board keeps
    its current session until the first COMMAND of the new one arrives, authenticated with the new
    session key, from the address the HELLO came from; then the new session takes over and that
    address becomes the board's only peer.  The board keeps the last ``HANDSHAKE_WINDOW`` pending
    handshakes per address (8 in all).

One owner per arm
    While the current session is alive (a COMMAND within ``SESSION_ALIVE`` s), a HELLO of another
    bridge process (another ``instance``) is answered BUSY, unless its take-over flag is set; the
    same process re-opening its session (a link timeout) is not refused.  When a session of
    another instance takes over, the board tells the old peer with CLOSED (its session, its next
    seq, reason u8: 1 = taken over), so that bridge stops and says so.

    Genuine frames of no more use are counted ``stale`` by the PC, not rejected: answers to HELLOs
    it has given up on, and frames of its previous session still in flight when it opened the new
    one (verified with the old session key; a copy of one is a replay).

Sequence numbers
    u64 per direction and session, starting at 1, strictly increasing (gaps allowed: a datagram may
    be lost).  A frame whose number is not above the last accepted one is rejected and counted.

Messages (bodies)
    COMMAND  PC -> board   dac 2 x i16, flags u8          DAC set-points; flags bit 0 = enable
                                                         (0: outputs held at 0 V)
    STATUS   board -> PC   counter 2 x u32,               quadrature counters (wrap at 2^32),
                           velocity 2 x i32,              velocities [counts/s],
                           board_time_us u32,             board clock [us, wraps],
                           faults u16,                    fault bits,
                           last_command_seq u64,          the last command applied,
                           applied_dac 2 x i16            and the DAC values it applied

DAC values are signed 16-bit: +-32767 is the drives' full-scale input voltage.

Unauthenticated mode: with an empty secret both sides still compute the MAC (it then only detects
transmission errors).  The bridge uses it only when ``allow_unauthenticated`` is set.
"""

from __future__ import annotations

from collections import Counter, deque, OrderedDict
from dataclasses import dataclass
import hashlib
import hmac
import os
import struct
import time
from typing import Callable, Hashable, Iterator

from scara_model import saturate

__all__ = [
    'PROTOCOL_VERSION',
    'DAC_FULL_SCALE',
    'MAC_SIZE',
    'NONCE_SIZE',
    'Hello',
    'Cookie',
    'Busy',
    'Closed',
    'HelloReply',
    'Command',
    'Status',
    'ProtocolError',
    'FrameSplitter',
    'encode',
    'decode',
    'unframe_datagram',
    'cobs_encode',
    'cobs_decode',
    'FAULT_BITS',
    'volts_to_dac',
    'dac_to_volts',
    'session_key',
    'PcLink',
    'BoardLink',
]

PROTOCOL_VERSION = (3, 0)
DAC_FULL_SCALE = 32767  # counts for the full-scale voltage
MAX_FRAME = 256  # bytes of a decoded frame; longer ones are rejected
MAC_SIZE = 16
NONCE_SIZE = 16
# HELLOs of one attempt the PC still waits for an answer to, and handshakes per address the board
# keeps pending: the same number, so the first answer the PC takes is to a handshake the board
# still holds, however many retries queued up while the board was busy.
HANDSHAKE_WINDOW = 4
TO_BOARD, TO_PC = 1, 2  # directions, in the MAC
INSTANCE_SIZE = 8
COOKIE_PERIOD = 1.0  # s; a cookie is valid in its period and the next
SESSION_ALIVE = 1.0  # s since its last COMMAND that a session keeps its arm against other PCs
FRESH_RATE, FRESH_BURST = 200.0, 50  # answers a second to unproven HELLOs with a new nonce
REPEAT_RATE, REPEAT_BURST = 20.0, 10  # ... and to the others (replays)
CLOSED_TAKEN_OVER = 1
_HELLO_PAD = 5  # bytes: a HELLO is larger than every answer to it

# Board fault bits (STATUS.faults).
FAULT_BITS = {
    0x0001: 'watchdog',  # the board's own: no command for too long (outputs to 0 V)
    0x0002: 'drive_fault',
    0x0004: 'encoder_fault',
    0x0008: 'overcurrent',
}

_T_HELLO, _T_HELLO_REPLY, _T_COMMAND, _T_STATUS, _T_COOKIE, _T_BUSY, _T_CLOSED = range(1, 8)
_HEADER = struct.Struct('<BBIQ')
_BODIES = {
    _T_HELLO: struct.Struct(f'<BBB{NONCE_SIZE}s{INSTANCE_SIZE}s{NONCE_SIZE}s{_HELLO_PAD}x'),
    _T_HELLO_REPLY: struct.Struct(f'<BBHII{NONCE_SIZE}s{NONCE_SIZE}s'),
    _T_COMMAND: struct.Struct('<hhB'),
    _T_STATUS: struct.Struct('<IIiiIHQhh'),
    _T_COOKIE: struct.Struct(f'<{NONCE_SIZE}s{NONCE_SIZE}s'),
    _T_BUSY: struct.Struct(f'<{NONCE_SIZE}sI'),
    _T_CLOSED: struct.Struct('<B'),
}
_DIRECTION = {
    _T_HELLO: TO_BOARD,
    _T_COMMAND: TO_BOARD,
    _T_HELLO_REPLY: TO_PC,
    _T_STATUS: TO_PC,
    _T_COOKIE: TO_PC,
    _T_BUSY: TO_PC,
    _T_CLOSED: TO_PC,
}
_NO_COOKIE = bytes(NONCE_SIZE)
_U64 = (1 << 64) - 1


class ProtocolError(ValueError):
    """
    A frame that cannot be used.

    ``kind`` names the reason for counting: framing, version, type, length, mac, replay, session,
    nonce, peer.
    """

    def __init__(self, kind: str, message: str) -> None:
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class Hello:
    seq: int
    nonce: bytes
    major: int = PROTOCOL_VERSION[0]
    minor: int = PROTOCOL_VERSION[1]
    session: int = 0
    takeover: bool = False
    instance: bytes = bytes(INSTANCE_SIZE)
    cookie: bytes = _NO_COOKIE


@dataclass(frozen=True)
class Cookie:
    seq: int
    nonce_pc: bytes
    cookie: bytes
    session: int = 0


@dataclass(frozen=True)
class Busy:
    seq: int
    nonce_pc: bytes
    retry_after_ms: int
    session: int = 0


@dataclass(frozen=True)
class Closed:
    seq: int
    session: int
    reason: int = CLOSED_TAKEN_OVER


@dataclass(frozen=True)
class HelloReply:
    seq: int
    session: int
    rate_hz: int
    counts_per_rev: tuple[int, int]
    nonce_pc: bytes
    nonce_board: bytes
    major: int = PROTOCOL_VERSION[0]
    minor: int = PROTOCOL_VERSION[1]


@dataclass(frozen=True)
class Command:
    seq: int
    dac: tuple[int, int]
    enable: bool
    session: int = 0


@dataclass(frozen=True)
class Status:
    seq: int
    counter: tuple[int, int]  # raw u32 quadrature counts
    velocity: tuple[int, int]  # counts/s
    board_time_us: int
    faults: int
    last_command_seq: int
    applied_dac: tuple[int, int]
    session: int = 0


Message = Hello | HelloReply | Command | Status | Cookie | Busy | Closed


# ---- primitives
# -----------------------------------------------------------------------------------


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
            raise ProtocolError('framing', 'COBS: zero byte inside a frame')
        i += 1
        end = i + code - 1
        if end > n:
            raise ProtocolError('framing', 'COBS: block runs past the end of the frame')
        block = data[i:end]
        if 0 in block:
            raise ProtocolError('framing', 'COBS: zero byte inside a frame')
        out += block
        i = end
        if code != 255 and i < n:
            out.append(0)  # every block but the last (and but full 254-byte ones) ends in a zero
    return bytes(out)


def volts_to_dac(volts: float, full_scale: float) -> int:
    """Volts to the signed DAC value, clamped to +-``full_scale`` (the drives' input range)."""
    v = saturate(volts, full_scale)  # NaN gives 0 V, never full scale
    return int(round(v / full_scale * DAC_FULL_SCALE))


def dac_to_volts(dac: int, full_scale: float) -> float:
    return dac * full_scale / DAC_FULL_SCALE


def session_key(secret: bytes, nonce_pc: bytes, nonce_board: bytes, session: int) -> bytes:
    return hmac.new(
        secret,
        b'vsfuzzy-link-v2' + nonce_pc + nonce_board + struct.pack('<I', session),
        hashlib.sha256,
    ).digest()


def _mac(key: bytes, frame: bytes, direction: int) -> bytes:
    return hmac.new(key, bytes((direction,)) + frame, hashlib.sha256).digest()[:MAC_SIZE]


# ---- messages
# -----------------------------------------------------------------------------------------


def _pack(msg: Message) -> tuple[int, int, bytes]:
    if isinstance(msg, Hello):
        return (
            _T_HELLO,
            0,
            _BODIES[_T_HELLO].pack(
                msg.major, msg.minor, 1 if msg.takeover else 0, msg.nonce, msg.instance, msg.cookie
            ),
        )
    if isinstance(msg, Cookie):
        return _T_COOKIE, 0, _BODIES[_T_COOKIE].pack(msg.nonce_pc, msg.cookie)
    if isinstance(msg, Busy):
        return _T_BUSY, 0, _BODIES[_T_BUSY].pack(msg.nonce_pc, msg.retry_after_ms)
    if isinstance(msg, Closed):
        return _T_CLOSED, msg.session, _BODIES[_T_CLOSED].pack(msg.reason)
    if isinstance(msg, HelloReply):
        return (
            _T_HELLO_REPLY,
            msg.session,
            _BODIES[_T_HELLO_REPLY].pack(
                msg.major,
                msg.minor,
                msg.rate_hz,
                *msg.counts_per_rev,
                msg.nonce_pc,
                msg.nonce_board,
            ),
        )
    if isinstance(msg, Command):
        return _T_COMMAND, msg.session, _BODIES[_T_COMMAND].pack(*msg.dac, 1 if msg.enable else 0)
    if isinstance(msg, Status):
        return (
            _T_STATUS,
            msg.session,
            _BODIES[_T_STATUS].pack(
                *msg.counter,
                *msg.velocity,
                msg.board_time_us,
                msg.faults,
                msg.last_command_seq,
                *msg.applied_dac,
            ),
        )
    raise TypeError(f'cannot encode {type(msg).__name__}')


def encode(msg: Message, key: bytes) -> bytes:
    """Return the wire bytes of a message, MAC'd with ``key``: COBS(frame) + 0x00."""
    mtype, session, body = _pack(msg)
    frame = _HEADER.pack(PROTOCOL_VERSION[0], mtype, session, msg.seq & _U64) + body
    return cobs_encode(frame + _mac(key, frame, _DIRECTION[mtype])) + b'\x00'


@dataclass(frozen=True)
class RawFrame:
    """A frame whose layout is valid but whose MAC is not checked yet (the key depends on it)."""

    mtype: int
    session: int
    seq: int
    fields: tuple
    signed: bytes
    mac: bytes

    def verify(self, key: bytes) -> None:
        if not hmac.compare_digest(_mac(key, self.signed, _DIRECTION[self.mtype]), self.mac):
            raise ProtocolError(
                'mac', 'MAC mismatch (not from the peer that holds the key, or corrupted)'
            )

    def message(self) -> Message:
        f, seq, session = self.fields, self.seq, self.session
        if self.mtype == _T_HELLO:
            return Hello(seq, f[3], f[0], f[1], 0, bool(f[2] & 1), f[4], f[5])
        if self.mtype == _T_COOKIE:
            return Cookie(seq, f[0], f[1])
        if self.mtype == _T_BUSY:
            return Busy(seq, f[0], f[1])
        if self.mtype == _T_CLOSED:
            return Closed(seq, session, f[0])
        if self.mtype == _T_HELLO_REPLY:
            return HelloReply(seq, session, f[2], (f[3], f[4]), f[5], f[6], f[0], f[1])
        if self.mtype == _T_COMMAND:
            return Command(seq, (f[0], f[1]), bool(f[2] & 1), session)
        return Status(seq, (f[0], f[1]), (f[2], f[3]), f[4], f[5], f[6], (f[7], f[8]), session)


def parse(encoded: bytes) -> RawFrame:
    """Return the layout of the bytes between two 0x00 delimiters (ProtocolError when unusable)."""
    if len(encoded) > 2 * MAX_FRAME:
        raise ProtocolError('length', f'frame too long ({len(encoded)} bytes)')
    frame = cobs_decode(encoded)
    if frame and frame[0] != PROTOCOL_VERSION[0]:
        raise ProtocolError(
            'version', f'protocol version {frame[0]}, this side speaks {PROTOCOL_VERSION[0]}'
        )
    if len(frame) < _HEADER.size + MAC_SIZE:
        raise ProtocolError('length', f'frame too short ({len(frame)} bytes)')
    if len(frame) > MAX_FRAME:
        raise ProtocolError('length', f'frame too long ({len(frame)} bytes)')
    version, mtype, session, seq = _HEADER.unpack_from(frame)
    body_struct = _BODIES.get(mtype)
    if body_struct is None:
        raise ProtocolError('type', f'unknown message type {mtype}')
    signed, mac = frame[:-MAC_SIZE], frame[-MAC_SIZE:]
    header_size = _HEADER.size
    body = signed[header_size:]
    if len(body) != body_struct.size:
        raise ProtocolError(
            'length',
            f'message type {mtype}: body of {len(body)} bytes, expected {body_struct.size}',
        )
    return RawFrame(mtype, session, seq, body_struct.unpack(body), signed, mac)


def decode(encoded: bytes, key: bytes) -> Message:
    """Parse and verify with one key (tests and tools; the sessions pick the key per type)."""
    raw = parse(encoded)
    raw.verify(key)
    return raw.message()


def unframe_datagram(data: bytes) -> bytes:
    """Return the encoded frame a UDP datagram carries: exactly one frame, ending with its 0x00."""
    if len(data) < 2 or not data.endswith(b'\x00') or data.count(0) != 1:
        raise ProtocolError('framing', 'a datagram must hold exactly one frame ending in 0x00')
    return data[:-1]


class FrameSplitter:
    """
    Serial lines: bytes as they arrive -> the encoded frames between 0x00 delimiters.

    Garbage ends at the next 0x00; a run without any delimiter is dropped once it is too long for a
    frame.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.overflows = 0

    def feed(self, data: bytes) -> Iterator[bytes]:
        self._buf += data
        while True:
            end = self._buf.find(0)
            if end < 0:
                if len(self._buf) > 4 * MAX_FRAME:
                    self._buf.clear()
                    self.overflows += 1
                return
            chunk = bytes(self._buf[:end])
            del self._buf[: end + 1]
            if chunk:
                yield chunk


# ---- sessions (pure state machines; the transports and the clocks are the caller's)
# ---------------


def _random_nonce() -> bytes:
    return os.urandom(NONCE_SIZE)


class _Counted:
    def __init__(self) -> None:
        self.good = 0
        self.rejected: Counter[str] = Counter()
        self.last_error = ''

    def _reject(self, exc: ProtocolError) -> None:
        self.rejected[exc.kind] += 1
        self.last_error = f'{exc.kind}: {exc}'

    @property
    def bad(self) -> int:
        return sum(self.rejected.values())


class PcLink(_Counted):
    """The bridge's end of a session: HELLO (cookie), then COMMANDs; board frames in, verified."""

    MAX_OUTSTANDING = HANDSHAKE_WINDOW
    MAX_SPENT = 32  # nonces of HELLOs given up on: a late answer to one is stale, not an error

    def __init__(
        self,
        secret: bytes,
        *,
        nonce: Callable[[], bytes] = _random_nonce,
        takeover: bool = False,
        instance: bytes | None = None,
    ) -> None:
        super().__init__()
        self.secret = secret
        self.takeover = takeover  # ask the board to take its arm from another PC's live session
        self.instance = instance or os.urandom(INSTANCE_SIZE)  # this process, across sessions
        self._nonce_source = nonce
        self._nonces: list[bytes] = []  # of the HELLOs of this attempt, not yet answered
        # Of earlier HELLOs of ours: a late answer is stale.
        self._spent: deque[bytes] = deque(maxlen=self.MAX_SPENT)
        self.stale = 0  # genuine frames no longer of use: see receive()
        self._hello_seq = 0
        self.session: int | None = None
        self._key = b''
        self._tx_seq = 0
        self._rx_seq = 0
        # The session before this one (id, key, last rx seq): its frames still in flight after a
        # reconnect are the board's, late, not a stranger's.
        self._previous: tuple[int, bytes, int] | None = None
        self.board: HelloReply | None = None

    @property
    def established(self) -> bool:
        return self.session is not None

    def hello(self) -> bytes:
        """
        Return a HELLO with a fresh nonce (and no cookie: the board answers with one).

        An answer to any of the last :data:`HANDSHAKE_WINDOW` HELLOs of this attempt counts (a
        retry must not make the answer to the first one an error); answers to older ones, which
        the board has forgotten, are counted stale.
        """
        nonce = self._nonce_source()
        self._nonces.append(nonce)
        if len(self._nonces) > self.MAX_OUTSTANDING:
            self._spent.append(self._nonces.pop(0))
        return self._hello(nonce, _NO_COOKIE)

    def hello_with_cookie(self, cookie: Cookie) -> bytes:
        """Return the HELLO that answers a COOKIE: the same nonce, with the board's cookie."""
        return self._hello(cookie.nonce_pc, cookie.cookie)

    def _hello(self, nonce: bytes, cookie: bytes) -> bytes:
        self._hello_seq += 1
        hello = Hello(
            self._hello_seq, nonce, takeover=self.takeover, instance=self.instance, cookie=cookie
        )
        return encode(hello, self.secret)

    def close(self) -> None:
        self._retire()
        self._spend()

    def _retire(self) -> None:
        if self.session is not None:
            self._previous = (self.session, self._key, self._rx_seq)
        self.session = None

    def _spend(self) -> None:
        self._spent.extend(self._nonces)
        self._nonces = []

    def command(self, dac: tuple[int, int], enable: bool) -> tuple[int, bytes]:
        """(seq, wire bytes) of a COMMAND in the current session."""
        if self.session is None:
            raise ProtocolError('session', 'no session: the handshake has not completed')
        self._tx_seq += 1
        return self._tx_seq, encode(Command(self._tx_seq, dac, enable, self.session), self._key)

    def receive(self, encoded: bytes) -> HelloReply | Status | Cookie | Busy | Closed | None:
        """
        Return the message a frame from the board carries, or None.

        None for a frame rejected (counted by kind in ``rejected``) and for a genuine one of no
        more use (counted in ``stale``): an answer to a HELLO already given up on, or a frame of
        the session before this one, still in flight when the link was re-opened.  A CLOSED ends
        the session (the board gave it to another PC).
        """
        try:
            msg = self._accept(parse(encoded))
        except ProtocolError as exc:
            self._reject(exc)
            return None
        if msg is not None:
            self.good += 1
        return msg

    def _ours(self, nonce_pc: bytes) -> bytes | None:
        """Return the outstanding nonce an answer echoes; None: stale; ProtocolError: not ours."""
        nonce = next((n for n in self._nonces if hmac.compare_digest(nonce_pc, n)), None)
        if nonce is None:
            if any(hmac.compare_digest(nonce_pc, n) for n in self._spent):
                return None  # the board answering a retry we no longer need
            raise ProtocolError('nonce', 'an answer to no HELLO of ours (replayed?)')
        return nonce

    def _accept(self, raw: RawFrame):
        if raw.mtype in (_T_COOKIE, _T_BUSY, _T_HELLO_REPLY):
            raw.verify(self.secret)
            msg = raw.message()
            nonce = self._ours(msg.nonce_pc)
            if nonce is None:
                self.stale += 1
                return None
            if raw.mtype != _T_HELLO_REPLY:
                return msg
            self._retire()
            self.session = msg.session
            self._key = session_key(self.secret, nonce, msg.nonce_board, msg.session)
            self._spend()  # one session per attempt: later replies are stale
            self._tx_seq = self._rx_seq = 0
            self.board = msg
            return msg
        if raw.mtype not in (_T_STATUS, _T_CLOSED):
            raise ProtocolError('type', f'message type {raw.mtype} is not for the PC')
        if self._previous is not None and raw.session == self._previous[0] != self.session:
            session, key, rx_seq = self._previous
            raw.verify(key)
            if raw.seq <= rx_seq:
                raise ProtocolError(
                    'replay', f'seq {raw.seq} of the previous session is not above {rx_seq}'
                )
            self._previous = (session, key, raw.seq)
            self.stale += 1  # sent before the board saw our new handshake
            return None
        if self.session is None or raw.session != self.session:
            raise ProtocolError(
                'session',
                f'a frame of session {raw.session:#010x}, ours is '
                f'{"none" if self.session is None else f"{self.session:#010x}"}',
            )
        raw.verify(self._key)
        if raw.seq <= self._rx_seq:
            raise ProtocolError(
                'replay', f'seq {raw.seq} is not above {self._rx_seq} (old or repeated)'
            )
        self._rx_seq = raw.seq
        msg = raw.message()
        if isinstance(msg, Closed):
            self._retire()
        return msg


@dataclass
class _BoardSession:
    session: int
    key: bytes
    peer: Hashable
    instance: bytes = bytes(INSTANCE_SIZE)
    nonce: bytes = b''
    reply: bytes = b''
    rx_seq: int = 0
    tx_seq: int = 0
    last_command: float = float('-inf')  # the board's clock [s]


class _Bucket:
    """Allow ``rate`` events a second, at most ``burst`` at once (a token bucket)."""

    def __init__(self, rate: float, burst: int) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self.at = float(burst), None

    def take(self, now: float) -> bool:
        if self.at is not None:
            self.tokens = min(self.burst, self.tokens + (now - self.at) * self.rate)
        self.at = now
        if self.tokens >= 1.0:
            self.tokens -= 1.0
            return True
        return False


class BoardLink(_Counted):
    """
    The board's end: one session at a time, given to another PC only as the docstring says.

    ``receive(encoded, peer, now)`` returns ``(message, reply)``: the COMMAND to apply (or None)
    and the bytes to send back to ``peer`` (a COOKIE, BUSY or HELLO_REPLY, or None); frames for
    other peers (a CLOSED to the PC whose session was taken over) wait in :meth:`take_outbox`.
    ``status(...)`` encodes a STATUS for the current peer.  ``now``: the board's clock [s]
    (monotonic; default ``time.monotonic()``).
    """

    MAX_PENDING = 8  # handshakes in progress, in all
    MAX_PENDING_PER_PEER = HANDSHAKE_WINDOW
    MAX_SEEN = 4096  # nonces remembered: a HELLO whose nonce is among them is a repeat
    MAX_USED = 256  # nonces of opened sessions: their HELLOs are replays
    MAX_REPLAYS = 256  # datagrams known to be replays, dropped before any MAC is computed

    def __init__(
        self,
        secret: bytes,
        rate_hz: int,
        counts_per_rev: tuple[int, int],
        *,
        nonce: Callable[[], bytes] = _random_nonce,
    ) -> None:
        super().__init__()
        self.secret = secret
        self.rate_hz = rate_hz
        self.counts_per_rev = counts_per_rev
        self._nonce_source = nonce
        self._cookie_secret = os.urandom(32)  # new at every boot: old cookies die with it
        self.current: _BoardSession | None = None
        self._pending: OrderedDict[int, _BoardSession] = OrderedDict()  # by session id
        self._seen: OrderedDict[bytes, None] = OrderedDict()
        self._used: OrderedDict[bytes, None] = OrderedDict()
        self._fresh = _Bucket(FRESH_RATE, FRESH_BURST)
        self._repeat = _Bucket(REPEAT_RATE, REPEAT_BURST)
        self._outbox: list[tuple[bytes, Hashable]] = []
        # The bytes of HELLOs seen again (replays): the same datagram once more costs a dict
        # look-up, not an HMAC, so a flood of one captured HELLO cannot outrun the board.
        self._replays: OrderedDict[bytes, float] = OrderedDict()
        self.replays_dropped = 0
        self.takeovers = 0
        self.cookies = 0  # COOKIE answers sent
        self.throttled = 0  # HELLOs of unproven addresses left unanswered (rate limit)
        self.busy = 0  # HELLOs of another PC refused while the arm's session was alive

    @property
    def peer(self) -> Hashable | None:
        return self.current.peer if self.current else None

    def take_outbox(self) -> list[tuple[bytes, Hashable]]:
        """Return (bytes, peer) of frames for peers other than the sender, and forget them."""
        out, self._outbox = self._outbox, []
        return out

    def receive(
        self, encoded: bytes, peer: Hashable, now: float | None = None
    ) -> tuple[Command | None, bytes | None]:
        now = time.monotonic() if now is None else now
        seen = self._replays.get(encoded)
        if seen is not None and now - seen < 2 * COOKIE_PERIOD:
            self.replays_dropped += 1
            return None, None
        try:
            out = self._accept(parse(encoded), peer, now, encoded)
        except ProtocolError as exc:
            self._reject(exc)
            return None, None
        self.good += 1
        return out

    def _cookie(self, peer: Hashable, nonce: bytes, period: int) -> bytes:
        data = struct.pack('<Q', period & _U64) + repr(peer).encode() + nonce
        return hmac.new(self._cookie_secret, data, hashlib.sha256).digest()[:NONCE_SIZE]

    def _remember(self, table: OrderedDict, key: bytes, limit: int) -> bool:
        """Add ``key``; returns whether it was there already."""
        known = key in table
        table[key] = None
        table.move_to_end(key)
        while len(table) > limit:
            table.popitem(last=False)
        return known

    def _accept(self, raw: RawFrame, peer: Hashable, now: float, encoded: bytes = b''):
        if raw.mtype == _T_HELLO:
            raw.verify(self.secret)
            return None, self._hello(raw.message(), peer, now, encoded)
        if raw.mtype != _T_COMMAND:
            raise ProtocolError('type', f'message type {raw.mtype} is not for the board')
        cur = self.current
        if cur is not None and raw.session == cur.session:
            if peer != cur.peer:
                raise ProtocolError(
                    'peer', f'COMMAND of the current session from {peer}, not its peer {cur.peer}'
                )
            raw.verify(cur.key)
            if raw.seq <= cur.rx_seq:
                raise ProtocolError(
                    'replay', f'COMMAND seq {raw.seq} is not above {cur.rx_seq} (old or repeated)'
                )
            cur.rx_seq = raw.seq
            cur.last_command = now
            return raw.message(), None
        pending = self._pending.get(raw.session)
        if pending is None or pending.peer != peer:
            raise ProtocolError(
                'session', f'COMMAND of unknown session {raw.session:#010x} from {peer}'
            )
        raw.verify(pending.key)
        # The new session proved itself: it takes over (a restarted bridge, a reconnect, a PC
        # that asked to take over, or the first one); the peer's other handshakes are void.
        for sid in [sid for sid, p in self._pending.items() if p.peer == peer]:
            del self._pending[sid]
        if cur is not None:
            self.takeovers += 1
            if cur.instance != pending.instance:
                cur.tx_seq += 1  # tell the PC that lost its arm, in its own session
                closed = encode(Closed(cur.tx_seq, cur.session, CLOSED_TAKEN_OVER), cur.key)
                self._outbox.append((closed, cur.peer))
        pending.rx_seq = raw.seq
        pending.last_command = now
        self._remember(self._used, pending.nonce, self.MAX_USED)
        self.current = pending
        return raw.message(), None

    def _note_replay(self, encoded: bytes, now: float) -> None:
        if encoded:
            self._replays[encoded] = now
            self._replays.move_to_end(encoded)
            while len(self._replays) > self.MAX_REPLAYS:
                self._replays.popitem(last=False)

    def _hello(
        self, hello: Hello, peer: Hashable, now: float, encoded: bytes = b''
    ) -> bytes | None:
        if hello.major != PROTOCOL_VERSION[0]:
            raise ProtocolError('version', f'HELLO for protocol {hello.major}')
        period = int(now // COOKIE_PERIOD)
        proven = any(
            hmac.compare_digest(hello.cookie, self._cookie(peer, hello.nonce, p))
            for p in (period, period - 1)
        )
        if not proven:
            # An unproven address: a COOKIE (smaller than the HELLO), no state, rate-limited;
            # a HELLO never seen before (the real bridge's) has a budget replays cannot drain.
            repeat = self._remember(self._seen, hello.nonce, self.MAX_SEEN)
            if repeat:
                self._note_replay(encoded, now)  # its copies are dropped unread from now on
            if not (self._repeat if repeat else self._fresh).take(now):
                self.throttled += 1
                return None
            self.cookies += 1
            cookie = Cookie(0, hello.nonce, self._cookie(peer, hello.nonce, period))
            return encode(cookie, self.secret)
        if hello.nonce in self._used:
            self._note_replay(encoded, now)
            raise ProtocolError('replay', 'HELLO of a session that was opened already')
        again = next(
            (p for p in self._pending.values() if p.peer == peer and p.nonce == hello.nonce), None
        )
        if again is not None:  # the same HELLO twice (a copy, or a retry): the same answer
            return again.reply if self._repeat.take(now) else None
        cur = self.current
        if (
            cur is not None
            and cur.instance != hello.instance
            and now - cur.last_command < SESSION_ALIVE
            and not hello.takeover
        ):
            self.busy += 1
            retry_ms = int((SESSION_ALIVE - (now - cur.last_command)) * 1000) + 1
            return encode(Busy(0, hello.nonce, retry_ms), self.secret)
        nonce_board = self._nonce_source()
        session = int.from_bytes(self._nonce_source()[:4], 'little') or 1
        pending = _BoardSession(
            session,
            session_key(self.secret, hello.nonce, nonce_board, session),
            peer,
            hello.instance,
            hello.nonce,
        )
        mine = [sid for sid, p in self._pending.items() if p.peer == peer]
        for sid in mine[: max(0, len(mine) - self.MAX_PENDING_PER_PEER + 1)]:
            del self._pending[sid]  # a peer's oldest handshakes make room for its newest
        self._pending[session] = pending
        while len(self._pending) > self.MAX_PENDING:
            self._pending.popitem(last=False)
        pending.tx_seq += 1
        reply = HelloReply(
            pending.tx_seq, session, self.rate_hz, self.counts_per_rev, hello.nonce, nonce_board
        )
        pending.reply = encode(reply, self.secret)
        return pending.reply

    def status(
        self,
        counter,
        velocity,
        board_time_us: int,
        faults: int,
        last_command_seq: int,
        applied_dac,
    ) -> bytes | None:
        cur = self.current
        if cur is None:
            return None
        cur.tx_seq += 1
        return encode(
            Status(
                cur.tx_seq,
                tuple(counter),
                tuple(velocity),
                board_time_us,
                faults,
                last_command_seq,
                tuple(applied_dac),
                cur.session,
            ),
            cur.key,
        )
