"""The byte links a runtime speaks over: TCP (:mod:`socket`) and serial lines (pyserial).

URLs: ``tcp://HOST:PORT`` and ``serial:///dev/ttyUSB0?baud=115200`` (baud 115200 by
default; 8 data bits, no parity, one stop bit). A link has ``read(timeout)`` (the
bytes that came, ``b""`` when none came in time; :class:`LinkClosed` when the link is
gone), ``write(data)`` and ``close()``. pyserial is imported only for a serial URL
(``pip install 'drifter[hardware]'``).
"""

from __future__ import annotations

import socket
from dataclasses import dataclass
from typing import Any, Protocol
from urllib.parse import parse_qs, urlsplit

__all__ = ["Link", "LinkClosed", "SocketLink", "Target", "open_link", "parse_url"]

DEFAULT_BAUD = 115200


class LinkClosed(ConnectionError):
    """The other side is gone (closed, reset, unplugged)."""


class Link(Protocol):
    def read(self, timeout: float) -> bytes: ...

    def write(self, data: bytes) -> None: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class Target:
    """Where a URL points: ``kind`` ``"tcp"`` (``host``, ``port``) or ``"serial"`` (``device``, ``baud``)."""

    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD

    @property
    def url(self) -> str:
        """The target as a URL (the form :func:`parse_url` reads)."""
        if self.kind == "tcp":
            host = f"[{self.host}]" if ":" in self.host else self.host  # an IPv6 address
            return f"tcp://{host}:{self.port}"
        return f"serial://{self.device}" + (f"?baud={self.baud}" if self.baud != DEFAULT_BAUD else "")


def parse_url(url: str) -> Target:
    """The :class:`Target` of ``url``; ``ValueError`` naming the accepted forms otherwise."""
    forms = "tcp://HOST:PORT or serial:///dev/DEVICE?baud=N"
    parts = urlsplit(url)
    try:
        if parts.scheme == "tcp" and parts.hostname and parts.port is not None and parts.path in ("", "/"):
            return Target("tcp", host=parts.hostname, port=parts.port)
    except ValueError:
        pass  # a port that is no number
    if parts.scheme == "serial" and not parts.netloc and parts.path:
        query = parse_qs(parts.query, strict_parsing=bool(parts.query))
        unknown = sorted(set(query) - {"baud"})
        baud = query.get("baud", [str(DEFAULT_BAUD)])[-1]
        if not unknown and baud.isdigit() and int(baud) > 0:
            return Target("serial", device=parts.path, baud=int(baud))
    raise ValueError(f"cannot connect to {url!r}: expected {forms}")


class SocketLink:
    """A connected TCP socket as a :class:`Link`."""

    def __init__(self, sock: socket.socket) -> None:
        self.sock = sock
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # one sentence, one packet

    def read(self, timeout: float) -> bytes:
        self.sock.settimeout(max(timeout, 0.0))
        try:
            data = self.sock.recv(4096)
        except TimeoutError:
            return b""
        except OSError as exc:
            raise LinkClosed(str(exc)) from None
        if not data:
            raise LinkClosed("closed by the other side")
        return data

    def write(self, data: bytes) -> None:
        self.sock.settimeout(5.0)
        try:
            self.sock.sendall(data)
        except OSError as exc:
            raise LinkClosed(str(exc)) from None

    def close(self) -> None:
        self.sock.close()


class SerialLink:
    """A serial port (pyserial) as a :class:`Link`."""

    def __init__(self, port: Any) -> None:
        self.port = port

    def read(self, timeout: float) -> bytes:
        from serial import SerialException

        try:
            if self.port.timeout != max(timeout, 0.0):  # setting it reconfigures the port
                self.port.timeout = max(timeout, 0.0)
            return self.port.read(max(1, self.port.in_waiting))
        except (SerialException, OSError) as exc:
            raise LinkClosed(str(exc)) from None

    def write(self, data: bytes) -> None:
        from serial import SerialException

        try:
            self.port.write(data)
        except (SerialException, OSError) as exc:
            raise LinkClosed(str(exc)) from None

    def close(self) -> None:
        self.port.close()


def open_link(target: Target, timeout: float) -> Link:
    """Connect to ``target`` within ``timeout`` [s]; ``OSError`` if it cannot be reached."""
    if target.kind == "tcp":
        return SocketLink(socket.create_connection((target.host, target.port), timeout=timeout))
    try:
        import serial
    except ImportError:
        raise OSError("a serial link needs pyserial: pip install 'drifter[hardware]'") from None
    try:
        return SerialLink(serial.Serial(target.device, baudrate=target.baud, timeout=timeout,
                                        write_timeout=timeout))
    except (serial.SerialException, ValueError) as exc:
        raise OSError(f"cannot open {target.device}: {exc}") from None
