"""The link protocol v3 (pure): framing, MAC, cookies, sessions, replay, ownership, keys."""

import math
import os
import struct

import pytest
from scara_board_link.counters import CounterUnwrapper, counts_to_u32
from scara_board_link.keys import create_key, KeyFileError, load_key
from scara_board_link.protocol import (
    BoardLink,
    Busy,
    Closed,
    cobs_decode,
    cobs_encode,
    Command,
    Cookie,
    COOKIE_PERIOD,
    DAC_FULL_SCALE,
    dac_to_volts,
    decode,
    encode,
    FrameSplitter,
    Hello,
    HelloReply,
    parse,
    PcLink,
    ProtocolError,
    REPEAT_BURST,
    SESSION_ALIVE,
    Status,
    unframe_datagram,
    volts_to_dac,
)

KEY = bytes(range(32))
N1, N2 = b'\x11' * 16, b'\x22' * 16
MESSAGES = [
    Hello(1, N1),
    Hello(3, N1, takeover=True, instance=b'\x07' * 8, cookie=N2),
    Cookie(0, N1, N2),
    Busy(0, N1, 999),
    Closed(9, 7),
    HelloReply(2, 0xDEADBEEF, 200, (38400, 25600), N1, N2),
    Command(2**64 - 1, (32767, -32767), True, 7),
    Command(1, (0, 0), False, 7),
    Status(7, (0xFFFFFFFF, 0), (-123456, 987654), 0xFFFFFFFF, 0x0001, 2**40, (-32767, 100), 7),
    Status(8, (0, 12800), (0, 0), 0, 0, 0, (0, 0), 7),
]


@pytest.mark.parametrize(
    'data',
    [
        b'',
        b'\x00',
        b'\x00\x00',
        b'\x11\x00\x22',
        bytes(range(256)),
        b'\xff' * 253,
        b'\xff' * 254,
        b'\xff' * 255,
        b'\x01' * 600,
    ],
)
def test_cobs_round_trip(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert cobs_decode(enc) == data


@pytest.mark.parametrize('msg', MESSAGES)
def test_round_trip(msg):
    wire = encode(msg, KEY)
    assert wire.endswith(b'\x00') and wire.count(0) == 1
    assert decode(wire[:-1], KEY) == msg


@pytest.mark.parametrize('msg', MESSAGES)
def test_every_single_bit_corruption_is_rejected(msg):
    wire = encode(msg, KEY)[:-1]
    for i in range(len(wire)):
        for bit in range(8):
            bad = bytearray(wire)
            bad[i] ^= 1 << bit
            # A flip may break the COBS code, the layout or the MAC, or create a 0x00 that splits
            # the frame: either way nothing may come out.
            for chunk in FrameSplitter().feed(bytes(bad) + b'\x00'):
                with pytest.raises(ProtocolError):
                    decode(chunk, KEY)


@pytest.mark.parametrize('msg', MESSAGES)
def test_another_key_or_direction_is_rejected(msg):
    wire = encode(msg, KEY)[:-1]
    with pytest.raises(ProtocolError, match='MAC') as err:
        decode(wire, b'another key of sixteen bytes')
    assert err.value.kind == 'mac'
    # The same bytes with the type of the other direction (a frame reflected to its sender) fail.
    frame = bytearray(cobs_decode(wire))
    frame[1] = {1: 2, 2: 1, 3: 4, 4: 3, 5: 1, 6: 1, 7: 3}[frame[1]]
    with pytest.raises(ProtocolError):
        decode(cobs_encode(bytes(frame)), KEY)


def test_datagrams_hold_exactly_one_frame_and_streams_resynchronise():
    one = encode(MESSAGES[2], KEY)
    assert unframe_datagram(one) == one[:-1]
    for bad in (one[:-1], one + one, b'\x00'):
        with pytest.raises(ProtocolError) as err:
            unframe_datagram(bad)
        assert err.value.kind == 'framing'
    with pytest.raises(ProtocolError):  # a byte glued to the front
        decode(unframe_datagram(b'\x05' + one), KEY)
    splitter = FrameSplitter()
    garbage = bytes([0x13, 0x37, 0x42, 0x99, 0x00, 0x05, 0x01, 0x02, 0x00])
    chunks = list(splitter.feed(garbage + one + b'\xde\xad' + encode(MESSAGES[4], KEY)))
    good = []
    for c in chunks:
        try:
            good.append(decode(c, KEY))
        except ProtocolError:
            pass
    assert good == [MESSAGES[2]]  # the second frame has garbage glued to its front
    splitter = FrameSplitter()
    assert list(splitter.feed(bytes([0x7F]) * 5000)) == [] and splitter.overflows == 1
    assert list(splitter.feed(one)) == [one[:-1]]


def test_version_1_and_unknown_types_are_errors():
    v1 = struct.pack('<BBH', 1, 3, 1) + struct.pack('<hhB', 0, 0, 0) + b'\x00\x00'
    with pytest.raises(ProtocolError, match='protocol version 1') as err:
        parse(cobs_encode(v1 + bytes(16)))
    assert err.value.kind == 'version'
    frame = struct.pack('<BBIQ', 3, 42, 0, 1) + bytes(16)
    with pytest.raises(ProtocolError, match='unknown message type 42'):
        parse(cobs_encode(frame))


def counter(start):
    n = iter(range(start, 10**6))
    return lambda: next(n).to_bytes(16, 'little')


def answer(board, pc, hello, peer='bridge', now=None):
    """Return the board's answer to a HELLO after the cookie round trip (None: the PC drops it)."""
    cmd, cookie = board.receive(hello[:-1], peer, now)
    assert cmd is None and cookie is not None and len(cookie) < len(hello)
    msg = pc.receive(cookie[:-1])
    if msg is None:
        return None  # a cookie for a HELLO the PC has given up on: stale
    assert isinstance(msg, Cookie)
    return board.receive(pc.hello_with_cookie(msg)[:-1], peer, now)[1]


def handshake(board, pc, peer='bridge', now=None):
    reply = answer(board, pc, pc.hello(), peer, now)
    assert isinstance(pc.receive(reply[:-1]), HelloReply) and pc.established
    seq, data = pc.command((0, 0), False)
    cmd, reply = board.receive(data[:-1], peer, now)
    assert isinstance(cmd, Command) and reply is None
    return cmd


def status(board):
    return board.status((1, 2), (0, 0), 5000, 0, 1, (0, 0))[:-1]


def test_a_session_opens_only_with_the_key_and_then_carries_both_directions():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    stranger = PcLink(b'not the key of this arm', nonce=counter(100))
    assert board.receive(stranger.hello()[:-1], 'x') == (None, None)  # not even a cookie
    assert board.rejected['mac'] == 1 and board.current is None
    assert board.status((0, 0), (0, 0), 0, 0, 0, (0, 0)) is None  # no session: silent
    pc = PcLink(KEY, nonce=counter(200))
    handshake(board, pc)
    assert board.peer == 'bridge'
    msg = pc.receive(status(board))
    assert isinstance(msg, Status) and msg.counter == (1, 2)


def test_replayed_old_and_foreign_frames_are_rejected_and_counted():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    handshake(board, pc)
    seq, data = pc.command((32767, 32767), True)
    assert board.receive(data[:-1], 'bridge')[0].dac == (32767, 32767)
    for _ in range(3):  # the same frame again: replay
        assert board.receive(data[:-1], 'bridge') == (None, None)
    assert board.rejected['replay'] == 3
    _, newer = pc.command((0, 0), False)
    _, older = pc.command((1, 1), True)  # sent later, but arrives...
    assert board.receive(older[:-1], 'bridge')[0] is not None
    assert board.receive(newer[:-1], 'bridge') == (None, None)  # ...before: old now
    assert board.rejected['replay'] == 4
    _, other = pc.command((5, 5), True)  # a valid frame from another address
    assert (
        board.receive(other[:-1], 'attacker') == (None, None)
        and board.rejected['session'] + board.rejected['peer'] == 1
    )
    st = status(board)
    assert pc.receive(st) is not None and pc.receive(st) is None and pc.rejected['replay'] == 1


def test_a_replayed_hello_never_takes_the_session_and_gets_no_reply():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    first = pc.hello()
    _, cookie = board.receive(first[:-1], 'bridge')
    with_cookie = pc.hello_with_cookie(pc.receive(cookie[:-1]))
    _, reply = board.receive(with_cookie[:-1], 'bridge')
    assert isinstance(pc.receive(reply[:-1]), HelloReply)
    _, data = pc.command((0, 0), False)
    assert board.receive(data[:-1], 'bridge')[0] is not None
    # An attacker replays both recorded HELLOs from its own address: a cookie for its address at
    # most, never a HELLO_REPLY, and the session stays the bridge's.
    _, answer1 = board.receive(first[:-1], 'attacker')
    _, answer2 = board.receive(with_cookie[:-1], 'attacker')  # the cookie is not its address's
    assert isinstance(decode(answer1[:-1], KEY), Cookie) and isinstance(
        decode(answer2[:-1], KEY), Cookie
    )
    assert board.peer == 'bridge' and len(board._pending) == 0
    # ...and from the bridge's own address (spoofed): a replay, dropped unread.
    assert board.receive(with_cookie[:-1], 'bridge') == (None, None)
    assert board.replays_dropped == 1 and board.peer == 'bridge'
    # A recorded HELLO_REPLY does not open a session on another PC either.
    pc2 = PcLink(KEY, nonce=counter(300))
    pc2.hello()
    assert pc2.receive(reply[:-1]) is None and pc2.rejected['nonce'] == 1 and not pc2.established


def test_a_bridge_of_another_process_is_refused_while_the_session_lives_unless_it_takes_over():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    first = PcLink(KEY, nonce=counter(200))
    handshake(board, first, now=10.0)
    second = PcLink(KEY, nonce=counter(400))
    busy = answer(board, second, second.hello(), 'second', now=10.2)
    msg = second.receive(busy[:-1])
    assert isinstance(msg, Busy) and 0 < msg.retry_after_ms <= SESSION_ALIVE * 1000
    assert board.busy == 1 and board.peer == 'bridge' and not second.established
    # The same process re-opening its own session (a link timeout) is not refused.
    first.close()
    handshake(board, first, now=10.3)
    assert board.take_outbox() == [] and board.takeovers == 1
    # With the take-over flag, the second one takes the arm at once, and the first is told.
    taker = PcLink(KEY, nonce=counter(600), takeover=True)
    handshake(board, taker, 'taker', now=10.4)
    assert board.peer == 'taker' and board.takeovers == 2
    [(closed, to)] = board.take_outbox()
    assert to == 'bridge'
    assert isinstance(first.receive(closed[:-1]), Closed) and not first.established
    # A session that stopped commanding for SESSION_ALIVE is free for anybody.
    late = PcLink(KEY, nonce=counter(800))
    handshake(board, late, 'late', now=10.4 + SESSION_ALIVE + 0.01)
    assert board.peer == 'late'


def test_a_cookie_expires_and_is_bound_to_the_address():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    _, cookie = board.receive(pc.hello()[:-1], 'bridge', 100.0)
    answer = pc.receive(cookie[:-1])
    # Three HELLOs echoing that cookie (each its own datagram: another sequence number).
    _, elsewhere = board.receive(pc.hello_with_cookie(answer)[:-1], 'bridge:other-port', 100.0)
    assert isinstance(decode(elsewhere[:-1], KEY), Cookie)  # bound to the address it was for
    late = pc.hello_with_cookie(answer)
    _, expired = board.receive(late[:-1], 'bridge', 100.0 + 2 * COOKIE_PERIOD + 0.01)
    assert isinstance(decode(expired[:-1], KEY), Cookie)  # expired: a new cookie, no session
    assert len(board._pending) == 0
    fresh = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(300))
    _, cookie = fresh.receive(pc.hello()[:-1], 'bridge', 100.0)
    hello = pc.hello_with_cookie(pc.receive(cookie[:-1]))
    _, reply = fresh.receive(hello[:-1], 'bridge', 100.0 + COOKIE_PERIOD)  # the next period
    assert isinstance(pc.receive(reply[:-1]), HelloReply)


def test_a_flood_of_replayed_hellos_from_many_addresses_neither_blocks_nor_is_reflected():
    """
    One captured HELLO from 2, then 500 source addresses at "58 k datagrams/s".

    The board answers a few small COOKIEs (never more bytes than it received), keeps no state for
    them, and the real bridge, whose HELLOs have fresh nonces, connects in the middle of the flood.
    """
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    captured = PcLink(KEY, nonce=counter(5000)).hello()
    received = sent = answered = 0
    t = 50.0
    for k in range(20_000):
        t += 1 / 58_000
        _, out = board.receive(captured[:-1], f'spoofed:{k % (2 if k < 10_000 else 500)}', t)
        received += len(captured)
        if out is not None:
            answered += 1
            sent += len(out)
            assert len(out) < len(captured)
        if k == 15_000:  # the real bridge, mid-flood
            pc = PcLink(KEY, nonce=counter(200))
            handshake(board, pc, 'bridge', now=t)
            assert board.peer == 'bridge'
    assert answered <= REPEAT_BURST + 20 * (t - 50.0) + 2 and len(board._pending) == 0
    assert sent < received / 1000 and board.throttled + board.replays_dropped >= 19_000
    assert board.replays_dropped >= 19_000  # copies dropped unread, no MAC computed


def test_pending_handshakes_are_per_address_and_bounded():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    reply = answer(board, pc, pc.hello())
    others = [PcLink(KEY, nonce=counter(5000 + 100 * i)) for i in range(12)]
    for i, other in enumerate(others):  # other proven peers with the key, a few HELLOs each
        for _ in range(3):
            answer(board, other, other.hello(), f'peer{i}')
    assert len(board._pending) == BoardLink.MAX_PENDING
    assert len([p for p in board._pending.values() if p.peer == 'peer11']) <= 4
    # The bridge's own handshake was pushed out by 12 proven peers: it retries and connects.
    assert pc.receive(reply[:-1]) is not None
    _, data = pc.command((0, 0), False)
    if board.receive(data[:-1], 'bridge')[0] is None:
        pc.close()
        handshake(board, pc)
    assert board.peer == 'bridge'


def test_a_retried_hello_opens_one_session_and_the_late_answer_is_stale_not_bad():
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    reply1 = answer(board, pc, pc.hello())
    reply2 = answer(board, pc, pc.hello())  # the PC retried before reply1 came
    assert isinstance(pc.receive(reply1[:-1]), HelloReply)
    assert pc.receive(reply2[:-1]) is None and pc.stale == 1 and pc.bad == 0
    _, data = pc.command((0, 0), False)
    assert board.receive(data[:-1], 'bridge')[0] is not None  # the board knew both handshakes
    assert isinstance(pc.receive(status(board)), Status)


@pytest.mark.parametrize('queued', [1, 3, PcLink.MAX_OUTSTANDING, 7, 12])
def test_a_board_slow_to_start_answers_queued_hellos_and_one_session_opens_without_errors(queued):
    """
    A board that was bound but busy (starting up) finds the PC's retried HELLOs queued.

    It answers each in turn; the first answer the PC still waits for opens a session the board
    still holds, and the answers to HELLOs the PC has given up on are stale, not bad frames.
    """
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    hellos = [pc.hello() for _ in range(queued)]
    cookies = [board.receive(h[:-1], 'bridge')[1] for h in hellos]
    answered = [pc.receive(c[:-1]) for c in cookies]  # stale for HELLOs given up on
    replies = [
        board.receive(pc.hello_with_cookie(c)[:-1], 'bridge')[1] for c in answered if c is not None
    ]
    opened = [pc.receive(r[:-1]) for r in replies]
    assert sum(isinstance(m, HelloReply) for m in opened) == 1
    assert pc.bad == 0 and pc.stale == queued - 1 and board.bad == 0
    _, data = pc.command((0, 0), False)
    assert isinstance(board.receive(data[:-1], 'bridge')[0], Command)
    assert isinstance(pc.receive(status(board)), Status)


def test_status_of_the_previous_session_after_a_reconnect_is_stale_but_its_replay_is_not():
    """
    The PC gave up on a session (link timeout: the board's host stalled) and opened a new one.

    The board, not yet aware, sends one more STATUS in the old session: late, genuine, counted
    stale.  A copy of an old STATUS is a replay, and a forged one fails the MAC.
    """
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    handshake(board, pc)
    old = status(board)
    assert isinstance(pc.receive(old), Status)
    pc.close()  # timed out
    reply = answer(board, pc, pc.hello())
    late = status(board)  # the old session is still the board's current one
    assert isinstance(pc.receive(reply[:-1]), HelloReply)
    assert pc.receive(late) is None and pc.stale == 1 and pc.bad == 0
    assert pc.receive(old) is None and pc.rejected['replay'] == 1
    forged = bytearray(cobs_decode(status(board)))
    forged[-1] ^= 1
    assert pc.receive(cobs_encode(bytes(forged))) is None and pc.rejected['mac'] == 1
    _, data = pc.command((0, 0), False)
    assert isinstance(board.receive(data[:-1], 'bridge')[0], Command) and board.takeovers == 1
    assert isinstance(pc.receive(status(board)), Status) and (pc.stale, pc.bad) == (1, 2)


def test_a_second_answer_replacing_the_session_before_its_first_status_costs_no_bad_frame():
    """The first STATUS was slower than the back-off: a retried HELLO opened another session."""
    board = BoardLink(KEY, 200, (38400, 25600), nonce=counter(1))
    pc = PcLink(KEY, nonce=counter(200))
    reply1 = answer(board, pc, pc.hello())
    assert isinstance(pc.receive(reply1[:-1]), HelloReply)
    _, first = pc.command((0, 0), False)
    assert isinstance(board.receive(first[:-1], 'bridge')[0], Command)
    in_flight = status(board)
    reply2 = answer(board, pc, pc.hello())  # the retry, before that STATUS came
    assert isinstance(pc.receive(reply2[:-1]), HelloReply)
    assert pc.receive(in_flight) is None and pc.bad == 0 and pc.stale == 1
    _, data = pc.command((0, 0), False)
    assert isinstance(board.receive(data[:-1], 'bridge')[0], Command)
    assert isinstance(pc.receive(status(board)), Status) and board.takeovers == 1


def test_key_files_must_be_owner_only(tmp_path):
    path = tmp_path / 'keys' / 'arm.key'
    key = create_key(path)
    assert len(key) == 32 and load_key(path) == key
    assert (os.stat(path).st_mode & 0o777) == 0o600
    with pytest.raises(FileExistsError):
        create_key(path)  # never overwritten
    os.chmod(path, 0o644)
    with pytest.raises(KeyFileError, match='chmod 600'):
        load_key(path)
    os.chmod(path, 0o600)
    short = tmp_path / 'short.key'
    short.write_text('abcd\n')
    os.chmod(short, 0o600)
    with pytest.raises(KeyFileError, match='at least 16'):
        load_key(short)
    with pytest.raises(KeyFileError, match='does not exist'):
        load_key(tmp_path / 'missing.key')


def test_dac_scaling():
    assert (
        volts_to_dac(10.0, 10.0) == DAC_FULL_SCALE and volts_to_dac(-12.0, 10.0) == -DAC_FULL_SCALE
    )
    assert dac_to_volts(volts_to_dac(3.3, 10.0), 10.0) == pytest.approx(3.3, abs=1e-3)
    assert volts_to_dac(5.0, 5.0) == DAC_FULL_SCALE


def test_counter_wrap_around():
    c = CounterUnwrapper(38400)
    start = 2**32 - 100
    assert c.update(start) == pytest.approx(-100 * 2 * math.pi / 38400)
    assert c.update(counts_to_u32(start + 250)) == pytest.approx(
        150 * 2 * math.pi / 38400
    )  # wrapped
    assert c.update(counts_to_u32(start - 50)) == pytest.approx(
        -150 * 2 * math.pi / 38400
    )  # and back
    flipped = CounterUnwrapper(25600, sign=-1, offset=0.5)
    assert flipped.update(12800) == pytest.approx(-math.pi + 0.5)
    assert flipped.velocity(25600) == pytest.approx(-2 * math.pi)
    c.reset()
    assert c.update(0) == 0.0


def test_board_clock_keeps_the_board_intervals():
    from scara_board_link.counters import BoardClock

    clock = BoardClock()
    # Statuses every 5000 us on the board, received with jitter (and one very late).
    arrivals = [(0, 1_000_300), (5000, 1_006_100), (10000, 1_010_400), (15000, 1_019_900)]
    stamps = [clock.stamp_ns(b, t * 1000) for b, t in arrivals]
    assert [b - a for a, b in zip(stamps, stamps[1:])] == [5_000_000] * 3
    # A status that arrives earlier than the offset allows re-anchors the mapping (never in the
    # future).
    s = clock.stamp_ns(20000, 1_020_250 * 1000)
    assert s <= 1_020_250 * 1000
    wrap = BoardClock()
    a = wrap.stamp_ns(2**32 - 2500, 10**9)
    b = wrap.stamp_ns(2500, 10**9 + 5_000_000)  # the u32 us counter wrapped
    assert b - a == 5_000_000


def test_a_nan_voltage_gives_zero_on_the_dac_not_full_scale():
    assert volts_to_dac(math.nan, 10.0) == 0
    assert volts_to_dac(1e300, 10.0) == DAC_FULL_SCALE
    assert volts_to_dac(-math.inf, 10.0) == -DAC_FULL_SCALE
