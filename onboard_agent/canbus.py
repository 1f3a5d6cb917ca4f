"""Which CAN bus: a channel string, as the command line and the configuration give it, opened with python-can.

- ``socketcan:can0`` (a bare ``can0`` means the same): the Linux SocketCAN interface, as on the mower;
- ``virtual:NAME``: python-can's in-process bus, for tests within one process;
- ``socketcand:CHANNEL@HOST:PORT``: a bus served over TCP by a socketcand daemon (or the simulator rig's
  hub, :mod:`onboard_agent.sim.can_hub`), shared by separate processes where SocketCAN is not available.
"""

from __future__ import annotations

import logging
from typing import Any

import can

SOCKETCAND = "socketcand"


class _SplitFrameFilter(logging.Filter):
    """python-can's socketcand interface warns whenever a TCP read ends inside a frame, which is how TCP
    delivers a stream and not a fault (the rest comes with the next read): that warning is left out."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Got incomplete message")


logging.getLogger("can.interfaces.socketcand.socketcand").addFilter(_SplitFrameFilter())


def parse_channel(spec: str) -> tuple[str, str]:
    """``"socketcan:can0"`` -> ``("socketcan", "can0")``; a bare ``"can0"`` means socketcan.

    A socketcand channel also names its server: ``"socketcand:can0@127.0.0.1:29536"``.
    """
    interface, sep, channel = spec.partition(":")
    if not sep:
        return "socketcan", spec
    if not interface or not channel:
        raise ValueError(
            f"CAN channel must look like INTERFACE:CHANNEL (socketcan:can0, virtual:sim), got {spec!r}"
        )
    if interface == SOCKETCAND:
        socketcand_server(channel)
    return interface, channel


def socketcand_server(channel: str) -> tuple[str, str, int]:
    """``"can0@127.0.0.1:29536"`` -> ``("can0", "127.0.0.1", 29536)``."""
    name, at, server = channel.partition("@")
    host, colon, port = server.rpartition(":")
    if not (name and at and host and colon and port.isdigit() and 0 < int(port) < 65536):
        raise ValueError(
            f"a socketcand channel must look like socketcand:CHANNEL@HOST:PORT "
            f"(socketcand:can0@127.0.0.1:29536), got {channel!r}"
        )
    return name, host.strip("[]"), int(port)


def open_bus(interface: str, channel: str, **options: Any) -> can.BusABC:
    """A python-can bus on ``interface`` and ``channel`` (as :func:`parse_channel` returns them)."""
    if interface == SOCKETCAND:
        name, host, port = socketcand_server(channel)
        # tcp_tune: TCP_NODELAY, so a frame goes out at once and not when Nagle's algorithm lets it
        return can.Bus(interface=SOCKETCAND, channel=name, host=host, port=port, tcp_tune=True, **options)
    return can.Bus(interface=interface, channel=channel, **options)
