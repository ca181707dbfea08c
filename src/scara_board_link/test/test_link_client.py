"""The bridge's link thread against a board answering over real UDP sockets (no ROS)."""

import contextlib
import threading
import time

from scara_board_link.client import LinkClient
from scara_board_link.protocol import BoardLink, Command, HelloReply, parse
from scara_board_link.transport import UdpTransport
from scara_hardware.testing import wait_for

KEY = bytes(range(32))


class SlowBoard:
    """
    A board that answers HELLOs at once but sends its first STATUS only ``first_status_after`` s.

    After the COMMAND that completes the handshake (a board busy, or a frame in a slow queue);
    then one STATUS per 5 ms.
    """

    def __init__(self, first_status_after: float) -> None:
        self.transport = UdpTransport()
        self.link = BoardLink(KEY, 200, (38400, 25600))
        self.first_status_after = first_status_after
        self.hellos = 0
        self.commanded_at = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @property
    def address(self):
        return self.transport.local_address

    def _run(self) -> None:
        while not self._stop.is_set():
            for encoded, peer in self.transport.frames(0.005):
                msg, reply = self.link.receive(encoded, peer)
                if reply is not None:
                    if isinstance(parse(reply[:-1]).message(), HelloReply):
                        self.hellos += 1  # handshakes answered (the cookies before them aside)
                    self.transport.send(reply, peer)
                if isinstance(msg, Command) and self.commanded_at is None:
                    self.commanded_at = time.monotonic()
            if (
                self.commanded_at is not None
                and time.monotonic() - self.commanded_at >= self.first_status_after
            ):
                self.transport.send(
                    self.link.status((0, 0), (0, 0), 0, 0, 0, (0, 0)), self.link.peer
                )

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(2.0)
        self.transport.close()


@contextlib.contextmanager
def running_client(board, events):
    """Run the bridge's link thread to ``board``; note its callbacks in ``events``."""
    client = LinkClient(
        lambda: UdpTransport(remote=board.address),
        KEY,
        link_timeout=0.25,
        max_backoff=1.0,
        on_status=lambda status, now: events.append('status'),
        on_reply=lambda reply: events.append('reply'),
        on_lost=lambda why: events.append(f'lost: {why}'),
        on_error=lambda text: events.append(f'error: {text}'),
    )
    client.start()
    try:
        yield client
    finally:
        client.stop()
        client.close()


def test_a_first_status_slower_than_the_back_off_does_not_start_another_handshake():
    events = []
    with SlowBoard(first_status_after=0.15) as board, running_client(board, events) as client:
        assert wait_for(lambda: client.connected, 3.0), events
        with client.lock:
            figures = client.figures()
    # The back-off (50 ms) passed three times while the session waited for its STATUS.
    assert board.hellos == 1 and figures['handshakes'] == 1, (board.hellos, figures)
    assert figures['frames_bad'] == 0 and figures['frames_stale'] == 0
    assert events[:2] == ['reply', 'status'], events


def test_a_session_that_never_delivers_is_given_up_after_the_link_timeout():
    events = []
    with SlowBoard(first_status_after=1e9) as board, running_client(board, events) as client:
        assert wait_for(lambda: board.hellos >= 2, 3.0), board.hellos
        retried = time.monotonic()
    assert not client.connected and events.count('reply') >= 2
    assert retried - board.commanded_at >= 0.2  # the link timeout, not the 50 ms back-off
