"""NMEA byte sources for the real agent: a serial port (pyserial) or a TCP stream (e.g. an NTRIP caster's
rover output, gpsd's raw port, or a receiver's Ethernet port).

``open_source("tcp://host:port")`` or ``open_source("/dev/ttyUSB0")`` (optionally ``"/dev/ttyUSB0@115200"``).
``read()`` returns whatever bytes arrived within the timeout (possibly none) and never raises on a timeout;
a closed connection raises :class:`SourceClosed`.
"""

from __future__ import annotations

import socket
from typing import Protocol


class SourceClosed(ConnectionError):
    pass


class NmeaSource(Protocol):
    def read(self) -> bytes: ...

    def close(self) -> None: ...


class TcpNmeaSource:
    def __init__(self, host: str, port: int, timeout: float = 0.2, connect_timeout: float = 5.0) -> None:
        self._sock = socket.create_connection((host, port), timeout=connect_timeout)
        self._sock.settimeout(timeout)

    def read(self) -> bytes:
        try:
            data = self._sock.recv(4096)
        except TimeoutError:
            return b""
        if not data:
            raise SourceClosed("GNSS TCP stream closed by the peer")
        return data

    def close(self) -> None:
        self._sock.close()


class SerialNmeaSource:
    def __init__(self, port: str, baudrate: int = 115200, timeout: float = 0.2) -> None:
        import serial  # pyserial; imported here so the simulator does not need a serial stack

        # serial_for_url also takes pyserial URLs (rfc2217://, socket://, loop:// for tests)
        self._serial = serial.serial_for_url(port, baudrate=baudrate, timeout=timeout)

    def read(self) -> bytes:
        n = max(1, self._serial.in_waiting)
        return self._serial.read(n)

    def write(self, data: bytes) -> None:
        """Send to the receiver (configuration commands; on ``loop://`` it comes back on ``read``)."""
        self._serial.write(data)

    def close(self) -> None:
        self._serial.close()


def open_source(spec: str) -> NmeaSource:
    """A source from ``tcp://host:port`` or a serial device path with an optional ``@baud``."""
    if spec.startswith("tcp://"):
        hostport = spec[len("tcp://") :]
        host, sep, port = hostport.rpartition(":")
        if not sep or not port.isdigit():
            raise ValueError(f"GNSS source {spec!r}: expected tcp://HOST:PORT")
        return TcpNmeaSource(host.strip("[]"), int(port))
    device, sep, baud = spec.partition("@")
    if sep and not baud.isdigit():
        raise ValueError(f"GNSS source {spec!r}: baud rate must be a number")
    return SerialNmeaSource(device, int(baud) if sep else 115200)
