import socket
import threading

import pytest

from onboard_agent.gps.receiver import GnssReceiver
from onboard_agent.gps.source import SerialNmeaSource, SourceClosed, TcpNmeaSource, open_source
from onboard_agent.sim import nmea_emit
from protocol.geo import LocalFrame


def test_tcp_source_reads_a_local_stream_into_the_receiver():
    frame = LocalFrame(8.54, 47.37)
    lon, lat = frame.to_wgs84(5.0, -3.0)
    payload = b"garbage\r\n" + nmea_emit.gga(36000.0, lat, lon, 4) + nmea_emit.hdt(45.0)
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def serve():
        conn, _ = server.accept()
        with conn:
            conn.sendall(payload[:20])
            conn.sendall(payload[20:])

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    src = open_source(f"tcp://127.0.0.1:{port}")
    assert isinstance(src, TcpNmeaSource)
    rx = GnssReceiver(frame)
    try:
        with pytest.raises(SourceClosed):
            for _ in range(100):
                rx.feed(src.read(), t=0.0)
    finally:
        src.close()
        server.close()
        thread.join(timeout=2)
    assert rx.fix is not None and abs(rx.fix.x - 5.0) < 1e-3 and abs(rx.fix.y + 3.0) < 1e-3
    assert rx.heading.yaw(0.0, 1) is not None
    assert rx.rejected == 1


def test_bad_source_specs_are_rejected():
    with pytest.raises(ValueError):
        open_source("tcp://localhost")
    with pytest.raises(ValueError):
        open_source("/dev/ttyUSB0@fast")


def test_serial_source_reads_through_pyserial():
    src = open_source("loop://@9600")
    assert isinstance(src, SerialNmeaSource)
    frame = LocalFrame(8.54, 47.37)
    rx = GnssReceiver(frame)
    try:
        src.write(nmea_emit.hdt(270.0))
        for _ in range(5):
            rx.feed(src.read(), t=0.0)
    finally:
        src.close()
    yaw, source = rx.heading.yaw(0.0, 1)
    assert source == "hdt" and abs(abs(yaw) - 3.14159) < 1e-3
