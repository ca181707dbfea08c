"""
Byte transports for the board link: UDP and a serial port (pyserial; a pseudo-terminal in tests).

All of them: ``send(bytes)``, ``frames(timeout) -> list[(encoded frame, peer)]`` (empty when
nothing arrived), ``close()``.  UDP hands over one frame per datagram (a datagram is decoded on its
own, so nobody else's bytes can break a frame); the PC side keeps only datagrams from the board's
address and port and counts the others as ``foreign``.  A serial line is point to point: its bytes
are split at the 0x00 delimiters.
"""

from __future__ import annotations

import os
import select
import socket
import termios
import tty
from typing import Any, Callable, Mapping

from .protocol import FrameSplitter, ProtocolError, unframe_datagram

__all__ = [
    'transport_factory',
    'LinkError',
    'UdpTransport',
    'SerialTransport',
    'PtyTransport',
    'open_transport',
    'resolve_udp',
]

SERIAL_PEER = 'serial'


class LinkError(OSError):
    """The transport failed (port missing, device gone); the bridge reconnects with back-off."""


def resolve_udp(host: str, port: int) -> tuple[str, int]:
    """(IPv4 address, port) of a board address; LinkError when the name does not resolve."""
    try:
        infos = socket.getaddrinfo(host, port, socket.AF_INET, socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise LinkError(f"board address '{host}' does not resolve: {exc}") from None
    return infos[0][4][0], int(port)


class UdpTransport:
    """
    Datagrams, one frame each, to and from ``remote``.

    The PC side: only the remote's datagrams are accepted.  With ``remote=None`` every sender is
    handed over with its address (the board side decides).
    """

    def __init__(
        self, local: tuple[str, int] = ('127.0.0.1', 0), remote: tuple[str, int] | None = None
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(local)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f'cannot bind UDP {local[0]}:{local[1]}: {exc.strerror}') from exc
        self.sock.setblocking(False)
        self.remote = remote
        self.foreign = 0  # datagrams from anybody but the remote (PC side)
        self.malformed = 0  # datagrams that are not exactly one frame
        self.last_error = ''

    @property
    def local_address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def send(self, data: bytes, to: tuple[str, int] | None = None) -> None:
        to = to or self.remote
        if to is None:
            return
        try:
            self.sock.sendto(data, to)
        except OSError as exc:  # e.g. ECONNREFUSED reported for an earlier datagram
            raise LinkError(f'UDP send to {to}: {exc.strerror}') from exc

    def frames(
        self, timeout: float = 0.0, limit: int = 256
    ) -> list[tuple[bytes, tuple[str, int]]]:
        if timeout > 0 and not select.select([self.sock], [], [], timeout)[0]:
            return []
        out = []
        for _ in range(limit):
            try:
                data, addr = self.sock.recvfrom(2048)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                continue  # ICMP for an earlier datagram: the peer is not there (yet)
            if self.remote is not None and addr != self.remote:
                self.foreign += 1
                continue
            try:
                out.append((unframe_datagram(data), addr))
            except ProtocolError as exc:
                self.malformed += 1
                self.last_error = str(exc)
        return out

    def close(self) -> None:
        self.sock.close()


class _StreamFrames:
    """Shared by the serial and pty transports: bytes -> frames at the 0x00 delimiters."""

    def _split(self, data: bytes) -> list[tuple[bytes, str]]:
        return [(chunk, SERIAL_PEER) for chunk in self.splitter.feed(data)]

    @property
    def malformed(self) -> int:
        return self.splitter.overflows


class SerialTransport(_StreamFrames):
    """A serial port through pyserial (a USB-serial adapter, or the slave side of a pty)."""

    def __init__(self, port: str, baud: int = 921600) -> None:
        import serial

        self.splitter = FrameSplitter()
        self.foreign = 0
        try:
            self.port = serial.Serial(port, baudrate=baud, timeout=0, write_timeout=0.1)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f'cannot open serial port {port}: {exc}') from exc

    def send(self, data: bytes) -> None:
        import serial

        try:
            self.port.write(data)
        except (serial.SerialException, OSError) as exc:
            raise LinkError(f'serial write: {exc}') from exc

    def frames(self, timeout: float = 0.0) -> list[tuple[bytes, str]]:
        import serial

        try:
            if timeout > 0 and not select.select([self.port.fileno()], [], [], timeout)[0]:
                return []
            data = self.port.read(self.port.in_waiting) if self.port.in_waiting else b''
        except (serial.SerialException, OSError, TypeError) as exc:
            raise LinkError(f'serial read: {exc}') from exc
        return self._split(data)

    def close(self) -> None:
        self.port.close()


class PtyTransport(_StreamFrames):
    """The board's end of a pseudo-terminal pair; ``slave_name`` is the path the PC side opens."""

    def __init__(self) -> None:
        self.splitter = FrameSplitter()
        self.master, slave = os.openpty()
        tty.setraw(slave)  # no line discipline: bytes pass untouched
        attrs = termios.tcgetattr(slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        self.slave_name = os.ttyname(slave)
        self._slave = slave  # kept open so the pty survives PC reconnects
        os.set_blocking(self.master, False)

    def send(self, data: bytes, to=None) -> None:
        try:
            os.write(self.master, data)
        except BlockingIOError:
            pass  # PC side not reading: drop, as a full UART would
        except OSError as exc:
            raise LinkError(f'pty write: {exc.strerror}') from exc

    def frames(self, timeout: float = 0.0) -> list[tuple[bytes, str]]:
        if timeout > 0 and not select.select([self.master], [], [], timeout)[0]:
            return []
        try:
            data = os.read(self.master, 4096)
        except BlockingIOError:
            return []
        except OSError as exc:
            raise LinkError(f'pty read: {exc.strerror}') from exc
        return self._split(data)

    def close(self) -> None:
        os.close(self.master)
        os.close(self._slave)


def open_transport(
    kind: str,
    *,
    address: tuple[str, int] = ('127.0.0.1', 9750),
    local_port: int = 0,
    serial_port: str = '',
    baud: int = 921600,
):
    """
    Return the PC side of the link.

    'udp' to a resolved (address, port), or 'serial' on serial_port.
    """
    if kind == 'udp':
        local = '127.0.0.1' if address[0].startswith('127.') else '0.0.0.0'
        return UdpTransport((local, local_port), address)
    if kind == 'serial':
        return SerialTransport(serial_port, baud)
    raise LinkError(f"transport must be 'udp' or 'serial', got '{kind}'")


def transport_factory(p: Mapping[str, Any]) -> tuple[Callable[[], object], str]:
    """
    Return (a function that opens the PC side of the link, where the link goes).

    ``p``: the bridge's ``transport``, ``address``, ``port``, ``local_port``, ``serial_port`` and
    ``baud``.  LinkError at once when it cannot work: an address that does not resolve, a missing
    serial port (the node refuses to start rather than retrying forever).
    """
    address, port, local_port = p['address'], p['port'], p['local_port']
    serial_port, baud = p['serial_port'], p['baud']
    if p['transport'] == 'udp':
        remote = resolve_udp(address, port)
        where = f'{remote[0]}:{remote[1]}'
        return lambda: open_transport('udp', address=remote, local_port=local_port), where
    if not os.path.exists(serial_port):
        raise LinkError(f'serial port {serial_port} does not exist (parameter serial_port)')
    return lambda: open_transport('serial', serial_port=serial_port, baud=baud), serial_port
