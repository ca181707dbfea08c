"""
The PC's side of the board link as a small worker.

A thread that blocks on the transport, opens the session (HELLO with back-off), verifies every
frame, hands STATUS messages to a callback and notices a silent board.  No ROS: the bridge node
supplies callbacks and sends commands through it.
"""

from __future__ import annotations

from collections import deque
import threading
import time
from typing import Callable

from .protocol import Busy, Closed, Cookie, HelloReply, PcLink, ProtocolError, Status
from .transport import LinkError

__all__ = ['LinkClient']

FIRST_BACKOFF = 0.05


class LinkClient:
    """
    The link thread and its callbacks.

    ``on_status(status, now)``, ``on_reply(reply)``, ``on_lost(why)``, ``on_error(text)`` and
    ``on_internal(text)`` (an exception in this thread's own code; default: ``on_error``) are
    called on the link thread with :attr:`lock` held; every other caller takes the lock too.
    """

    def __init__(
        self,
        open_transport: Callable[[], object],
        secret: bytes,
        *,
        link_timeout: float,
        max_backoff: float,
        on_status,
        on_reply,
        on_lost,
        on_error,
        on_internal=None,
        takeover: bool = False,
    ) -> None:
        self._open = open_transport
        self.link = PcLink(secret, takeover=takeover)
        self.link_timeout = link_timeout
        self.max_backoff = max_backoff
        self._on_status, self._on_reply, self._on_lost, self._on_error = (
            on_status,
            on_reply,
            on_lost,
            on_error,
        )
        self._on_internal = on_internal or on_error
        self.transport = None
        self.connected = False
        self.backoff = FIRST_BACKOFF
        self.next_attempt = 0.0
        self.last_status = 0.0
        self.counts = {
            'status': 0,
            'timeouts': 0,
            'reconnects': 0,
            'handshakes': 0,
            'board_busy': 0,  # the board refused us: another PC's session drives the arm
            'taken_over': 0,  # the board gave our session to another PC
        }
        self.handshake_started = 0.0
        self.handshake_time = float('nan')  # s from the first HELLO to the first STATUS, last time
        self.sent_at: dict[int, float] = {}
        self.rtt: deque[float] = deque(maxlen=500)
        self.lock = threading.RLock()
        self.on_thread_start = None  # called first on the link thread
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, name='board-link', daemon=True)

    def start(self) -> None:
        self._thread.start()

    # ---- sending -----------------------------------------------------------------------------
    def send_command(self, dac: tuple[int, int], enable: bool) -> None:
        """Return a COMMAND in the current session (nothing without one)."""
        if self.transport is None or not self.link.established:
            return
        seq, data = self.link.command(dac, enable)
        self.sent_at[seq] = time.monotonic()
        if len(self.sent_at) > 1000:
            self.sent_at.pop(next(iter(self.sent_at)))
        try:
            self.transport.send(data)
        except LinkError as exc:
            self._lost(f'write failed: {exc}')
            self._drop_transport()

    def _hello(self, now: float) -> None:
        if now < self.next_attempt:
            return
        if not self.handshake_started:
            self.handshake_started = now
        self.next_attempt = now + self.backoff
        self.backoff = min(self.backoff * 2.0, self.max_backoff)
        try:
            if self.transport is None:
                self.transport = self._open()
            self.transport.send(self.link.hello())
        except LinkError as exc:
            self._on_error(f'board not reachable: {exc}; next attempt in {self.backoff:.2f} s')
            self._drop_transport()

    def _drop_transport(self) -> None:
        if self.transport is not None:
            try:
                self.transport.close()
            except OSError:
                pass
        self.transport = None

    def _lost(self, why: str) -> None:
        was = self.connected
        self.connected = False
        self.link.close()
        self.backoff = FIRST_BACKOFF
        self.next_attempt = 0.0
        self.handshake_started = 0.0
        if was:
            self._on_lost(why)

    # ---- the thread ----------------------------------------------------------------------------
    def _loop(self) -> None:
        if self.on_thread_start is not None:
            self.on_thread_start()  # e.g. the real-time settings of this thread
        while not self._stop.is_set():
            with self.lock:
                now = time.monotonic()
                if not self.connected:
                    self._hello(now)
                transport = self.transport
            if transport is None:
                self._stop.wait(0.01)
                continue
            try:
                frames = transport.frames(0.01)  # blocks until a frame arrives or 10 ms pass
            except (LinkError, ValueError, OSError) as exc:
                with self.lock:
                    if transport is self.transport:
                        self._lost(f'read failed: {exc}')
                        self._drop_transport()
                continue
            with self.lock:
                try:
                    self._handle(frames)
                except Exception as exc:  # noqa: BLE001 - a driver thread must not die silently
                    if self._stop.is_set():
                        break
                    self._on_internal(
                        f'internal error in the link thread: {type(exc).__name__}: {exc}'
                    )

    def _handle(self, frames) -> None:
        now = time.monotonic()
        for encoded, _peer in frames:
            msg = self.link.receive(encoded)
            if isinstance(msg, Cookie):  # the board checks our address first
                try:
                    self.transport.send(self.link.hello_with_cookie(msg))
                except LinkError as exc:
                    self._on_error(f'board not reachable: {exc}')
            elif isinstance(msg, Busy):
                self.counts['board_busy'] += 1
                self.next_attempt = max(self.next_attempt, now + msg.retry_after_ms * 1e-3)
                self._on_error(
                    'the board is driving the arm for another PC (its session is alive): not '
                    'connecting; the takeover parameter takes it over'
                )
            elif isinstance(msg, Closed):
                self.counts['taken_over'] += 1
                self._on_error('the board gave this session to another PC (taken over)')
                self._lost('taken over by another PC')
            elif isinstance(msg, HelloReply):
                self.counts['handshakes'] += 1
                # The session is open; its first STATUS follows the COMMAND below within a board
                # cycle.  Another HELLO before the link timeout would only replace it.
                self.next_attempt = max(self.next_attempt, now + self.link_timeout)
                self._on_reply(msg)
                try:  # completes the handshake: 0 V, disabled
                    self.send_command((0, 0), False)
                except ProtocolError:
                    pass
            elif isinstance(msg, Status):
                if not self.connected:
                    self.connected = True
                    self.counts['reconnects'] += 1
                    self.handshake_time = (
                        now - self.handshake_started if self.handshake_started else float('nan')
                    )
                    self.handshake_started = 0.0
                self.last_status = now
                self.counts['status'] += 1
                sent = self.sent_at.pop(msg.last_command_seq, None)
                if sent is not None:
                    self.rtt.append(now - sent)
                self._on_status(msg, now)
        if self.connected and now - self.last_status > self.link_timeout:
            self.counts['timeouts'] += 1
            self._lost(f'no status for {self.link_timeout * 1e3:.0f} ms')

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    def close(self) -> None:
        self._drop_transport()

    # ---- figures ------------------------------------------------------------------------------
    def figures(self) -> dict:
        rtt = sorted(self.rtt)
        med = rtt[len(rtt) // 2] * 1e3 if rtt else float('nan')
        p99 = rtt[min(len(rtt) - 1, int(0.99 * len(rtt)))] * 1e3 if rtt else float('nan')
        t = self.transport
        rejected = dict(self.link.rejected)
        return {
            'frames_good': self.link.good,
            'frames_bad': self.link.bad,
            **{f'rejected_{k}': v for k, v in sorted(rejected.items())},
            'datagrams_foreign': getattr(t, 'foreign', 0) if t else 0,
            'datagrams_malformed': getattr(t, 'malformed', 0) if t else 0,
            'last_frame_error': self.link.last_error,
            'rtt_median_ms': f'{med:.3f}',
            'rtt_p99_ms': f'{p99:.3f}',
            'handshake_ms': f'{self.handshake_time * 1e3:.1f}',
            'frames_stale': self.link.stale,
            'session': f'{self.link.session:#010x}' if self.link.session is not None else 'none',
            **self.counts,
        }
