"""
The hardware bridge's backend ``link``: the project's I/O board over protocol v3.

:class:`BoardLinkBackend` implements :class:`scara_hardware.interface.Backend` with the link
thread (:class:`~.client.LinkClient`), the key (:mod:`.keys`) and the conversions
(:class:`BoardIO`).  The board has no brake of its own (the bridge's brake law brakes) and no
state machine (``want`` is not asked: enable is a bit of every COMMAND).  Installed under the
entry-point group ``scara_hardware.backends`` as ``link``.
"""

from __future__ import annotations

import time
from typing import Sequence

from scara_hardware.interface import Backend, BusEvents, JointSample
from vsfuzzy_params.realtime import apply_thread_settings, LatenessCounter, RealtimeError

from .client import LinkClient
from .counters import BoardClock, CounterUnwrapper
from .keys import resolve_secret
from .protocol import dac_to_volts, HelloReply, Status, volts_to_dac
from .transport import LinkError, transport_factory

__all__ = ['BoardIO', 'BoardLinkBackend']


class BoardIO:
    """
    The conversions between the I/O board and the joints.

    In: 32-bit quadrature counters unwrapped to rad (offsets, signs), velocities in rad/s, the DAC
    values the board applied as torques, the board's sample time mapped to this host's clock.
    Out: torques [N m, within the motors' limits: the bridge's Drive clamps] converted with the
    drive gain to DAC values (the DAC's range is the drives' input range, +-full scale).
    """

    def __init__(
        self,
        counts_per_rev: Sequence[int],
        signs: Sequence[int],
        offsets: Sequence[float],
        volts_per_newton_metre: Sequence[float],
        volts_full_scale: float,
    ) -> None:
        self.counts_per_rev = tuple(int(c) for c in counts_per_rev)
        self.counters = [
            CounterUnwrapper(c, int(s), o) for c, s, o in zip(self.counts_per_rev, signs, offsets)
        ]
        self.clock = BoardClock()
        self.gain = tuple(volts_per_newton_metre)
        self.full_scale = volts_full_scale

    @classmethod
    def from_parameters(cls, p, model) -> 'BoardIO':
        return cls(
            p['counts_per_rev'],
            p['signs'],
            p['offsets'],
            p['volts_per_newton_metre'],
            model.volts_full_scale,
        )

    def check_board(self, reply: HelloReply) -> str:
        """Return what is wrong with the board a session opened to ('' when it matches)."""
        if reply.counts_per_rev != self.counts_per_rev:
            return (
                f'the board reports {reply.counts_per_rev} counts per rev, configured '
                f'{self.counts_per_rev}: check counts_per_rev'
            )
        return ''

    def reset(self) -> None:
        """Forget the counters' and the clock's history (a new link session)."""
        for c in self.counters:
            c.reset()
        self.clock.reset()

    def sample(self, st: Status, now_ns: int) -> JointSample:
        """Return the sample of a STATUS frame received at ``now_ns`` [ns]."""
        pos = [self.counters[j].update(st.counter[j]) for j in (0, 1)]
        vel = [self.counters[j].velocity(st.velocity[j]) for j in (0, 1)]
        applied = [dac_to_volts(st.applied_dac[j], self.full_scale) / self.gain[j] for j in (0, 1)]
        # Stamped with the board's sample time (mapped to this clock), not with our receive time.
        return JointSample(self.clock.stamp_ns(st.board_time_us, now_ns), pos, vel, applied)

    def output(self, torque: Sequence[float]) -> tuple[int, int]:
        """Return the DAC values of torques [N m] (NaN: 0 V)."""
        return tuple(volts_to_dac(torque[j] * self.gain[j], self.full_scale) for j in (0, 1))


class BoardLinkBackend(Backend):
    """The I/O board behind the bridge (see the module docstring)."""

    title = 'link and drives'

    def __init__(
        self, opener, where: str, secret: bytes, p, model, events: BusEvents, realtime, clock_ns
    ) -> None:
        self.events, self.realtime, self.where, self.clock_ns = events, realtime, where, clock_ns
        self.transport = p['transport']
        self.sample_time = model.sample_time
        self.io = BoardIO.from_parameters(p, model)
        self.client = LinkClient(
            opener,
            secret,
            link_timeout=p['link_timeout'],
            max_backoff=p['reconnect_max_backoff'],
            on_status=self._on_status,
            on_reply=self._on_hello,
            on_lost=self._on_lost,
            on_error=events.error,
            on_internal=lambda text: events.fault('internal', text),
            takeover=p['takeover'],
        )
        self.client.on_thread_start = self._thread_settings
        self.lock = self.client.lock
        self.status_gaps = LatenessCounter(threshold=0.5e-3)  # STATUS later than a period
        self.realtime_applied = ''
        self._last_status: float | None = None
        self._session_open = False  # a STATUS of the current session came

    @classmethod
    def from_parameters(cls, p, model, events: BusEvents, realtime, clock_ns):
        """Return the backend; ValueError for a transport that cannot work."""
        try:
            opener, where = transport_factory(p)
        except LinkError as exc:
            raise ValueError(str(exc)) from exc
        secret, problem, note = resolve_secret(p['key_file'], p['allow_unauthenticated'])
        if note:
            (events.error if problem else events.warning)(note)
        backend = cls(opener, where, secret, p, model, events, realtime, clock_ns)
        backend.unauthenticated = problem  # the outputs stay disabled: DriveSafety refuses
        return backend

    def describe(self) -> str:
        auth = 'NOT authenticated' if self.unauthenticated else 'authenticated'
        return f'{self.transport} ({self.where}), {auth}'

    # ---- the bridge's calls ---------------------------------------------------------------------
    def start(self) -> None:
        self.client.start()

    def stop(self) -> None:
        self.client.stop()

    def close(self) -> None:
        self.client.close()

    def command(self, torque: tuple[float, float], enable: bool) -> None:
        self.client.send_command(self.io.output(torque), enable)

    def configure(self, p) -> None:
        self.client.link_timeout = p['link_timeout']
        self.client.max_backoff = p['reconnect_max_backoff']

    def diagnostics(self) -> dict:
        return {
            **self.client.figures(),
            **self.status_gaps.figures(),
            'realtime': self.realtime_applied or 'off',
        }

    def summary(self) -> str:
        c = self.client.counts
        return (
            f'{c["status"]} status frames, bad {self.client.link.bad}, timeouts {c["timeouts"]}'
        )

    # ---- the link thread's callbacks (lock held) --------------------------------------------
    def _thread_settings(self) -> None:
        try:
            self.realtime_applied = ', '.join(apply_thread_settings(self.realtime))
        except RealtimeError as exc:  # checked at start-up: only a changed limit gets here
            self.events.error(f'real-time settings: {exc}')

    def _on_hello(self, msg: HelloReply) -> None:
        problem = self.io.check_board(msg)
        if problem:
            self.events.error(problem)
        self.events.info(
            f'board v{msg.major}.{msg.minor} at {msg.rate_hz} Hz, session {msg.session:#010x}'
        )

    def _on_lost(self, why: str) -> None:
        self._session_open = False
        self.events.lost('link to the board', why)

    def _on_status(self, st: Status, now: float) -> None:
        arrival = time.monotonic()
        if self._last_status is not None:
            self.status_gaps.record(arrival - self._last_status - self.sample_time)
        self._last_status = arrival
        first = not self._session_open
        if first:  # a new session: the counters' and the clock's history goes
            self._session_open = True
            self.io.reset()
        self.events.sample(self.io.sample(st, self.clock_ns()))
        if first:
            ms = self.client.handshake_time * 1e3
            self.events.up(f'board connected (handshake {ms:.1f} ms)')
