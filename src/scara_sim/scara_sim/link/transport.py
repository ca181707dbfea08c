"""Byte transports for the board link: UDP and a serial port (pyserial; a pseudo-terminal in tests).

All of them: ``send(bytes)``, ``recv(timeout) -> bytes`` (b'' when nothing arrived), ``close()``.
"""

from __future__ import annotations

import os
import select
import socket
import termios
import tty

__all__ = ['LinkError', 'UdpTransport', 'SerialTransport', 'PtyTransport', 'open_transport']


class LinkError(OSError):
    """The transport failed (port missing, device gone); the bridge reconnects with back-off."""


class UdpTransport:
    """Datagrams to ``remote``; with ``remote=None`` the peer is learnt from the first datagram
    (the board side)."""

    def __init__(self, local: tuple[str, int] = ('127.0.0.1', 0), remote: tuple[str, int] | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind(local)
        except OSError as exc:
            self.sock.close()
            raise LinkError(f'cannot bind UDP {local[0]}:{local[1]}: {exc.strerror}') from exc
        self.sock.setblocking(False)
        self.remote = remote

    @property
    def local_address(self) -> tuple[str, int]:
        return self.sock.getsockname()

    def send(self, data: bytes) -> None:
        if self.remote is None:
            return
        try:
            self.sock.sendto(data, self.remote)
        except OSError as exc:        # e.g. ECONNREFUSED reported for an earlier datagram
            raise LinkError(f'UDP send to {self.remote}: {exc.strerror}') from exc

    def recv(self, timeout: float = 0.0) -> bytes:
        if timeout > 0 and not select.select([self.sock], [], [], timeout)[0]:
            return b''
        chunks = []
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except BlockingIOError:
                break
            except ConnectionRefusedError:
                continue              # ICMP for an earlier datagram: the peer is not there (yet)
            if self.remote is None:
                self.remote = addr
            chunks.append(data)
        return b''.join(chunks)

    def close(self) -> None:
        self.sock.close()


class SerialTransport:
    """A serial port through pyserial (a USB-serial adapter, or the slave side of a pty)."""

    def __init__(self, port: str, baud: int = 921600) -> None:
        import serial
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

    def recv(self, timeout: float = 0.0) -> bytes:
        import serial
        try:
            if timeout > 0 and not select.select([self.port.fileno()], [], [], timeout)[0]:
                return b''
            return self.port.read(self.port.in_waiting or 1) if self.port.in_waiting else b''
        except (serial.SerialException, OSError, TypeError) as exc:
            raise LinkError(f'serial read: {exc}') from exc

    def close(self) -> None:
        self.port.close()


class PtyTransport:
    """The board's end of a pseudo-terminal pair; ``slave_name`` is the path the PC side opens."""

    def __init__(self) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)                        # no line discipline: bytes pass untouched
        attrs = termios.tcgetattr(slave)
        attrs[3] &= ~termios.ECHO
        termios.tcsetattr(slave, termios.TCSANOW, attrs)
        self.slave_name = os.ttyname(slave)
        self._slave = slave                      # kept open so the pty survives PC reconnects
        os.set_blocking(self.master, False)

    def send(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except BlockingIOError:
            pass                                 # PC side not reading: drop, as a full UART would
        except OSError as exc:
            raise LinkError(f'pty write: {exc.strerror}') from exc

    def recv(self, timeout: float = 0.0) -> bytes:
        if timeout > 0 and not select.select([self.master], [], [], timeout)[0]:
            return b''
        try:
            return os.read(self.master, 4096)
        except BlockingIOError:
            return b''
        except OSError as exc:
            raise LinkError(f'pty read: {exc.strerror}') from exc

    def close(self) -> None:
        os.close(self.master)
        os.close(self._slave)


def open_transport(kind: str, *, address: str = '127.0.0.1', port: int = 9750, local_port: int = 0,
                   serial_port: str = '', baud: int = 921600):
    """The PC side of the link: 'udp' to address:port, or 'serial' on serial_port."""
    if kind == 'udp':
        return UdpTransport(('0.0.0.0' if address not in ('127.0.0.1', 'localhost') else '127.0.0.1',
                             local_port), (address, port))
    if kind == 'serial':
        return SerialTransport(serial_port, baud)
    raise LinkError(f"transport must be 'udp' or 'serial', got '{kind}'")
