"""
Emulator of the I/O board (DACs + quadrature counters) with the simulated arm behind it.

    ros2 run scara_fake_hardware device_emulator --udp 127.0.0.1:9750     # or, without ROS:
    python -m scara_fake_hardware.device_emulator --pty     # prints the serial port to open

At 200 Hz on the wall clock it integrates the plant (the same model and stick-slip code as the
simulator) with the torque of the last COMMAND (volts -> torque of the drives; 0 V while disabled),
then sends a STATUS: the quadrature counters (true angle in whole counts, 32-bit, wrapping), the
velocities, its clock, fault bits, the sequence number of the command applied and the DAC values
applied.  Like a real board it has its own watchdog: no command for ``--board-watchdog`` samples
puts the outputs to 0 V and sets the watchdog fault bit until commands return.

The link is protocol v3: it accepts a session only from a bridge that holds the same secret
(``--key-file``, default: the per-user default key, created owner-only on first use) and has proven
its address (a cookie), talks only to that session's peer, and hands a live session to another
bridge only when that bridge asks to take it over.

Fault injection: ``--drop P`` and ``--corrupt P`` (probability per outgoing frame), ``--delay-ms
D`` (every outgoing frame late by D ms), ``--disconnect-at T --disconnect-for D`` (silent for D
seconds).
"""

from __future__ import annotations

import argparse
from collections import deque
import math
from pathlib import Path
import random
import signal
import sys
import time

from scara_board_link.counters import counts_to_u32
from scara_board_link.keys import KeyFileError, load_key, load_or_create_default
from scara_board_link.protocol import BoardLink, dac_to_volts
from scara_board_link.transport import LinkError, PtyTransport, UdpTransport
from scara_model import load_model, Payload
from scara_sim.plant import ScaraPlant, SimConfig
from vsfuzzy_params.cli import host_port, number

from .arm import add_arm_options

FAULT_WATCHDOG = 0x0001


class BoardEmulator:
    def __init__(
        self,
        transport,
        secret: bytes,
        *,
        payload: Payload = Payload(),
        initial=(0.0, 0.0),
        counter_offset=(0, 0),
        drop: float = 0.0,
        corrupt: float = 0.0,
        delay: float = 0.0,
        disconnect_at: float | None = None,
        disconnect_for: float = 0.0,
        board_watchdog: int = 20,
        seed: int = 1,
        catch_up: bool = False,
    ) -> None:
        self.model = load_model()
        self.transport = transport
        self.plant = ScaraPlant(
            self.model, payload, SimConfig(quantise=False, velocity_measurement='true'), initial
        )
        self.rate_hz = int(round(1.0 / self.model.sample_time))
        self.counter_offset = counter_offset
        self.link = BoardLink(
            secret, self.rate_hz, tuple(j.counts_per_rev for j in self.model.joints)
        )
        self.peer = None
        self.full_scale = self.model.volts_full_scale
        self.rng = random.Random(seed)
        self.drop, self.corrupt, self.delay = drop, corrupt, delay
        self.disconnect_at, self.disconnect_for = disconnect_at, disconnect_for
        self.board_watchdog = board_watchdog
        self.dac = (0, 0)
        self.enabled = False
        self.last_seq = 0
        self.since_command = 10**9
        self.pending: deque[tuple[float, bytes, object]] = deque()
        self.sent = self.dropped = self.corrupted = 0
        self.catch_up = catch_up
        self.skipped_ticks = 0  # ticks lost to stalls of this host (not caught up by default)
        self.t0 = time.monotonic()

    def _counts(self, joint: int) -> int:
        step = self.model.joints[joint].radians_per_count
        return counts_to_u32(
            math.floor(self.plant.theta[joint] / step) + self.counter_offset[joint]
        )

    def _silent(self, now: float) -> bool:
        if self.disconnect_at is None:
            return False
        t = now - self.t0
        return self.disconnect_at <= t < self.disconnect_at + self.disconnect_for

    def _send(self, data: bytes | None, now: float, to=None) -> None:
        if data is None:
            return
        if self.rng.random() < self.drop:
            self.dropped += 1
            return
        if self.rng.random() < self.corrupt:
            data = bytearray(data)
            i = self.rng.randrange(len(data) - 1)
            data[i] ^= 1 << self.rng.randrange(8)
            data = bytes(data)
            self.corrupted += 1
        self.pending.append((now + self.delay, data, to or self.link.peer))

    def _flush(self, now: float) -> None:
        while self.pending and self.pending[0][0] <= now:
            _, data, to = self.pending.popleft()
            try:
                self.transport.send(data, to)
                self.sent += 1
            except LinkError:
                pass  # nobody listening: the PC is away

    RECEIVE_BUDGET = 0.002  # s of a 5 ms tick spent reading datagrams at most (a flood)

    def _receive(self, now: float) -> None:
        # Drain the socket while there is something to read, within the budget: a flood must not
        # fill the kernel's buffer (then the real bridge's datagrams are lost with the flood's),
        # nor hold the tick up.
        end = time.monotonic() + self.RECEIVE_BUDGET
        while True:
            try:
                frames = self.transport.frames(0.0)
            except LinkError:
                return
            self._handle_frames(frames, now)
            if not frames or time.monotonic() > end:
                return

    def _handle_frames(self, frames, now: float) -> None:
        for encoded, peer in frames:
            msg, reply = self.link.receive(encoded, peer, now)
            if reply is not None:
                self._send(reply, now, peer)
            for data, to in self.link.take_outbox():  # CLOSED to a PC whose arm was taken over
                self._send(data, now, to)
            if msg is not None:
                if peer != self.peer:
                    print(
                        f'[device_emulator] session {msg.session:#010x} from {peer}'
                        + (f' took over from {self.peer}' if self.peer is not None else ''),
                        flush=True,
                    )
                    self.peer = peer
                self.dac, self.enabled, self.last_seq = msg.dac, msg.enable, msg.seq
                self.since_command = 0

    def tick(self, now: float) -> None:
        """One board cycle: read commands, integrate 5 ms, send the status."""
        silent = self._silent(now)
        if not silent:
            self._receive(now)
        self.since_command += 1
        watchdog = self.since_command > self.board_watchdog
        applied = self.dac if (self.enabled and not watchdog) else (0, 0)
        torque = [
            self.model.volts_to_torque(j, dac_to_volts(applied[j], self.full_scale))
            for j in (0, 1)
        ]
        self.plant.step(torque)
        if silent:
            self.pending.clear()
            return
        vel = [
            int(round(self.plant.omega[j] / self.model.joints[j].radians_per_count))
            for j in (0, 1)
        ]
        # The board's clock is its sample counter (a hardware timer): 5000 us a tick.
        board_us = (self.plant.sample * int(round(self.model.sample_time * 1e6))) & 0xFFFFFFFF
        self._send(
            self.link.status(
                (self._counts(0), self._counts(1)),
                (vel[0], vel[1]),
                board_us,
                FAULT_WATCHDOG if watchdog else 0,
                self.last_seq,
                applied,
            ),
            now,
        )
        self._flush(now)

    def run(self, duration: float | None = None) -> None:
        period = self.model.sample_time
        next_tick = time.monotonic()
        end = None if duration is None else next_tick + duration
        while end is None or next_tick < end:
            now = time.monotonic()
            if now < next_tick:
                # Sleep in short steps so delayed frames go out on time.
                self._flush(now)
                time.sleep(min(next_tick - now, 0.0005))
                continue
            self.tick(now)
            next_tick += period
            late = now - next_tick
            if late > (10 if self.catch_up else 1) * period:
                # This host stalled (here: 20-30 ms every 0.5 s).  A real board would not, and the
                # PC beside it stalled with us; catching up would run the arm open loop on a stale
                # command for the whole stall, an artefact of the emulation.  So the emulated
                # world pauses with the host, as the simulator's real-time timer does.
                self.skipped_ticks += int(late / period)
                next_tick = now + period


def _interrupt(signum, frame):
    raise KeyboardInterrupt


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='device_emulator',
        description=__doc__.split('\n\n')[0],
        epilog='CiA 402 drives instead: ros2 run scara_fake_hardware cia402_emulator (its --help '
        'explains its options).  Exit codes: 0 done, 2 bad usage or a key that cannot be used.',
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--udp',
        type=host_port,
        default=('127.0.0.1', 9750),
        metavar='HOST:PORT',
        help='listen on UDP (default 127.0.0.1:9750)',
    )
    where.add_argument('--pty', action='store_true', help='a pseudo-terminal; its path is printed')
    parser.add_argument(
        '--key-file',
        metavar='PATH',
        help="the arm's link secret (owner-only file); default: the per-user default key "
        '($VSFUZZY_BOARD_KEY or ~/.config/vsfuzzy/board.key), created on first use',
    )
    parser.add_argument(
        '--allow-unauthenticated',
        action='store_true',
        help='accept sessions from a bridge without a key (anybody could drive the arm)',
    )
    add_arm_options(parser)
    parser.add_argument(
        '--counter-offset',
        type=number(-(2**32), 2**32, integer=True),
        nargs=2,
        default=(0, 0),
        metavar=('C1', 'C2'),
        help='counts added to the counters (e.g. near 2^32 to exercise the wrap)',
    )
    _fault_options(parser)
    _run_options(parser)
    return parser


def _fault_options(parser) -> None:
    """Add the fault injection: lost, corrupted, late frames, a silent board, its watchdog."""
    parser.add_argument(
        '--drop',
        type=number(0.0, 1.0),
        default=0.0,
        help='probability of dropping an outgoing frame',
    )
    parser.add_argument(
        '--corrupt',
        type=number(0.0, 1.0),
        default=0.0,
        help='probability of flipping a bit in one',
    )
    parser.add_argument(
        '--delay-ms',
        type=number(0.0, 10_000.0),
        default=0.0,
        help='delay of every outgoing frame [ms]',
    )
    parser.add_argument('--disconnect-at', type=number(0.0, 1e6), default=None, metavar='S')
    parser.add_argument('--disconnect-for', type=number(0.0, 1e6), default=0.0, metavar='S')
    parser.add_argument(
        '--board-watchdog',
        type=number(1, 100_000, integer=True),
        default=20,
        help='samples without a command -> 0 V',
    )


def _run_options(parser) -> None:
    """Add how long it runs, its random seed, its clock through host stalls, the ready file."""
    parser.add_argument(
        '--duration',
        type=number(0.0, 1e7, lo_exclusive=True),
        default=None,
        help='run this long [s], then exit',
    )
    parser.add_argument('--seed', type=number(0, 2**63, integer=True), default=1)
    parser.add_argument(
        '--catch-up',
        action='store_true',
        help='after a stall of this host run the missed ticks at once (as a board would '
        'while only the PC stalls); default: the emulated world pauses',
    )
    parser.add_argument(
        '--ready-file',
        metavar='PATH',
        help='written (with where the board listens) once the port is bound: a runner starts '
        'the bridge only then, and never against another board that holds the port',
    )


def _say(text: str, **kwargs) -> None:
    print(f'[device_emulator] {text}', flush=True, **kwargs)


def _secret(o) -> bytes:
    """Return the link secret the options ask for; KeyFileError when it cannot be used."""
    if o.allow_unauthenticated and not o.key_file:
        _say('WARNING: unauthenticated: anybody who reaches this port can drive the arm')
        return b''
    if o.key_file:
        return load_key(o.key_file)
    secret, path, created = load_or_create_default()
    if created:
        _say(f'created a new default link key {path} (owner-only)')
    return secret


def _open_transport(o, parser):
    """Return (the transport, where it listens); a UDP address that cannot be bound: usage."""
    if o.pty:
        transport = PtyTransport()
        return transport, f'serial port {transport.slave_name}'
    host, port = o.udp
    try:
        return UdpTransport((host, port)), f'UDP {host}:{port}'
    except LinkError as exc:
        parser.error(str(exc))


def _board(o, transport, secret: bytes) -> BoardEmulator:
    return BoardEmulator(
        transport,
        secret,
        payload=Payload(o.payload_mass, o.payload_inertia),
        initial=o.initial,
        counter_offset=tuple(o.counter_offset),
        drop=o.drop,
        corrupt=o.corrupt,
        delay=o.delay_ms * 1e-3,
        disconnect_at=o.disconnect_at,
        disconnect_for=o.disconnect_for,
        board_watchdog=o.board_watchdog,
        seed=o.seed,
        catch_up=o.catch_up,
    )


def _summary(board: BoardEmulator, transport) -> str:
    link = board.link
    return (
        f'stopped: {board.plant.sample} samples, frames sent {board.sent}, dropped '
        f'{board.dropped}, corrupted {board.corrupted}, received good {link.good} rejected '
        f'{dict(link.rejected)}, datagrams malformed {getattr(transport, "malformed", 0)}, '
        f'session takeovers {link.takeovers}, cookies {link.cookies}, throttled '
        f'{link.throttled}, replays dropped {link.replays_dropped}, busy refusals {link.busy}, '
        f'ticks skipped in host stalls {board.skipped_ticks}'
    )


def main(args=None) -> int:
    """Run the board emulator: options, the key, the transport, the board, until stopped."""
    parser = _parser()
    o = parser.parse_args(sys.argv[1:] if args is None else list(args))
    try:
        secret = _secret(o)
    except KeyFileError as exc:
        _say(f'cannot start: {exc}', file=sys.stderr)
        return 2
    transport, where_text = _open_transport(o, parser)
    board = _board(o, transport, secret)
    _say(f'board at {board.rate_hz} Hz on {where_text}')
    if o.ready_file:
        Path(o.ready_file).write_text(where_text + '\n')
    signal.signal(signal.SIGTERM, _interrupt)
    try:
        board.run(o.duration)
    except KeyboardInterrupt:
        pass
    finally:
        transport.close()
        _say(_summary(board, transport))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
