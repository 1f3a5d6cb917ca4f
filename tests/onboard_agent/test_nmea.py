import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from onboard_agent.gps.nmea import NmeaError, NmeaStream, parse_sentence
from onboard_agent.gps.receiver import GnssReceiver
from onboard_agent.sim import nmea_emit
from protocol.geo import LocalFrame

FRAME = LocalFrame(8.54, 47.37)


def test_gga_round_trip_is_sub_millimetre():
    rx = GnssReceiver(FRAME)
    for x, y in [(0.0, 0.0), (12.3456, -78.9012), (-140.0001, 95.5555), (0.0007, 0.0003)]:
        lon, lat = FRAME.to_wgs84(x, y)
        assert rx.feed(nmea_emit.gga(36000.25, lat, lon, 4), t=1.0) == 1
        fix = rx.fix
        assert fix.quality == 4
        assert math.hypot(fix.x - x, fix.y - y) < 1e-3
        assert fix.utc_s == pytest.approx(36000.25)


def test_gga_southern_and_western_hemispheres():
    msg = parse_sentence(nmea_emit.gga(0.0, -33.8567844, -151.2152967, 4))
    assert msg.lat == pytest.approx(-33.8567844, abs=1e-9)
    assert msg.lon == pytest.approx(-151.2152967, abs=1e-9)


def test_emitted_sentences_parse_with_pynmeagps():
    lon, lat = FRAME.to_wgs84(1.0, 2.0)
    for raw in (
        nmea_emit.hdt(123.456),
        nmea_emit.rmc(36000.0, lat, lon, 1.5, 45.0),
        nmea_emit.vtg(1.5, 45.0),
        nmea_emit.gst(36000.0, 0.014),
        nmea_emit.gga(36000.0, math.nan, math.nan, 0),
    ):
        assert not isinstance(parse_sentence(raw), NmeaError), raw


@pytest.mark.parametrize(
    ("raw", "reason"),
    [
        (b"$GNHDT,123.456,T*00\r\n", "checksum"),
        (b"$GNGGA,123519.00,4807.0381", "truncated"),
        (b"\xff\xfe\x00garbage", "NMEA"),
        (b"$GNHDT,12\xff.4,T*2C\r\n", "non-ASCII"),
    ],
)
def test_broken_sentences_give_clear_errors(raw, reason):
    result = parse_sentence(raw)
    assert isinstance(result, NmeaError)
    assert reason in result.reason


def test_nan_and_empty_fields_never_reach_the_tracker():
    rx = GnssReceiver(FRAME)
    bad_lat = nmea_emit.sentence("GNGGA,100000.00,nan,N,00832.4,E,4,12,0.7,50.0,M,47.0,M,1.0,0000")
    rx.feed(bad_lat, t=0.0)
    assert rx.fix is None or not math.isfinite(rx.fix.x)
    assert rx.rejected >= 1
    rx.feed(nmea_emit.sentence("GNHDT,nan,T"), t=0.0)
    rx.feed(nmea_emit.sentence("GNHDT,,T"), t=0.0)
    assert rx.heading.yaw(0.0, 1) is None


def test_pashr_gives_the_receivers_roll_and_pitch_and_bad_ones_are_refused():
    rx = GnssReceiver(FRAME)
    rx.feed(nmea_emit.pashr(36000.0, 90.0, 1.5, -2.25), t=3.0)
    assert rx.attitude is not None and rx.attitude.t == 3.0
    assert math.degrees(rx.attitude.roll) == pytest.approx(1.5)
    assert math.degrees(rx.attitude.pitch) == pytest.approx(-2.25)
    rx.feed(nmea_emit.sentence("PASHR,100000.00,90.00,T,,-2.0,,0.05,0.05,0.10,2,1"), t=4.0)
    rx.feed(nmea_emit.sentence("PASHR,100000.00,90.00,T,120.0,-2.0,,0.05,0.05,0.10,2,1"), t=4.0)
    assert rx.rejected == 2 and rx.attitude.t == 3.0  # the last good one stays


def test_stream_recovers_after_garbage_and_split_reads():
    stream = NmeaStream()
    good = nmea_emit.hdt(10.0)
    data = b"\x00\x13noise" + good[:7] + b"\r\n" + b"$$$" + good + good[:10]
    out = stream.feed(data)
    out += stream.feed(good[10:])
    parsed = [m for m in out if not isinstance(m, NmeaError)]
    assert len(parsed) == 2 and all(m.msgID == "HDT" for m in parsed)
    assert stream.errors >= 1


def test_overlong_line_without_end_is_dropped():
    stream = NmeaStream()
    out = stream.feed(b"$" + b"A" * 500)
    assert any(isinstance(m, NmeaError) for m in out)
    assert [m for m in stream.feed(nmea_emit.hdt(1.0)) if not isinstance(m, NmeaError)]


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=400))
def test_random_bytes_never_crash_the_reader(data):
    rx = GnssReceiver(FRAME)
    rx.feed(data, t=0.0)
    rx.feed(nmea_emit.hdt(90.0), t=0.1)  # and it keeps working afterwards
    assert rx.heading.yaw(0.1, 1) is not None or rx.stream.errors > 0


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=80), st.integers(min_value=0, max_value=60))
def test_corrupted_gga_never_crashes(noise, pos):
    lon, lat = FRAME.to_wgs84(3.0, 4.0)
    raw = bytearray(nmea_emit.gga(36000.0, lat, lon, 4))
    raw[pos : pos + len(noise)] = noise
    rx = GnssReceiver(FRAME)
    rx.feed(bytes(raw), t=0.0)
    if rx.fix is not None and math.isfinite(rx.fix.x):
        assert abs(rx.fix.x) < 1e7
