"""From NMEA sentences to GNSS fixes in the local frame.

GGA gives the position and the fix quality (and the measurement time), HDT the dual-antenna heading, RMC and
VTG the course and speed over ground, GST the position standard deviations, PASHR the roll and pitch of a
receiver with an IMU (what tilt compensation of the antenna needs on a slope). Fields that are empty, not
finite or out of range make the sentence count as an error; they never reach the tracker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import time as dtime

from pynmeagps import NMEAMessage

from onboard_agent.gps.heading import HeadingSelector
from onboard_agent.gps.nmea import NmeaError, NmeaStream
from protocol.geo import LocalFrame

KNOT = 1852.0 / 3600.0


@dataclass(frozen=True)
class Attitude:
    t: float  # agent time when received (s)
    roll: float  # rad, right side down positive
    pitch: float  # rad, bow up positive


@dataclass(frozen=True)
class GnssFix:
    t: float  # agent time when received (s)
    utc_s: float  # measurement time, seconds of the UTC day
    lat: float
    lon: float
    x: float  # local frame, antenna position (m)
    y: float
    quality: int  # GGA fix quality: 4 RTK fixed, 5 RTK float, 1 autonomous, 0 invalid
    num_sv: int
    hdop: float


def _finite(value: object) -> float | None:
    if isinstance(value, int | float) and math.isfinite(value):
        return float(value)
    return None


def _seconds(t: object) -> float | None:
    if isinstance(t, dtime):
        return t.hour * 3600 + t.minute * 60 + t.second + t.microsecond * 1e-6
    return None


class GnssReceiver:
    """Feeds NMEA bytes in, keeps the latest fix, heading, course and accuracy."""

    def __init__(self, frame: LocalFrame, heading: HeadingSelector | None = None) -> None:
        self.frame = frame
        self.stream = NmeaStream()
        self.heading = heading or HeadingSelector()
        self.fix: GnssFix | None = None  # last GGA, with or without a position
        self.fix_count = 0
        self.std_lat_lon: tuple[float, float] | None = None
        self.speed_over_ground: float | None = None
        self.attitude: Attitude | None = None  # last PASHR
        self.rejected = 0
        self.last_rejection = ""

    def _reject(self, reason: str) -> None:
        self.rejected += 1
        self.last_rejection = reason

    def feed(self, data: bytes, t: float) -> int:
        """Feed bytes received at agent time ``t``; returns the number of new GGA fixes."""
        new = 0
        for item in self.stream.feed(data):
            if isinstance(item, NmeaError):
                self._reject(item.reason)
                continue
            new += self._on_message(item, t)
        return new

    def _on_message(self, msg: NMEAMessage, t: float) -> int:
        ident = msg.msgID
        if ident == "GGA":
            return self._on_gga(msg, t)
        if ident == "HDT":
            hdg = _finite(getattr(msg, "headingT", None))
            if hdg is None or not 0.0 <= hdg <= 360.0:
                self._reject("HDT without a valid heading")
                return 0
            self.heading.on_true_heading(t, hdg)
        elif ident in ("RMC", "VTG"):
            cog = _finite(getattr(msg, "cog" if ident == "RMC" else "cogt", None))
            sog = _finite(getattr(msg, "spd" if ident == "RMC" else "sogn", None))
            if sog is not None:
                self.speed_over_ground = sog * KNOT
            if cog is not None and sog is not None:
                self.heading.on_course(t, cog, sog * KNOT)
        elif ident == "ASHR":
            roll = _finite(getattr(msg, "roll", None))
            pitch = _finite(getattr(msg, "pitch", None))
            if roll is None or pitch is None or abs(roll) > 90.0 or abs(pitch) > 90.0:
                self._reject("PASHR without a valid roll and pitch")
                return 0
            self.attitude = Attitude(t, math.radians(roll), math.radians(pitch))
        elif ident == "GST":
            s_lat = _finite(getattr(msg, "stdLat", None))
            s_lon = _finite(getattr(msg, "stdLong", None))
            if s_lat is not None and s_lon is not None:
                self.std_lat_lon = (s_lat, s_lon)
        return 0

    def _on_gga(self, msg: NMEAMessage, t: float) -> int:
        quality = msg.quality if isinstance(msg.quality, int) else 0
        utc = _seconds(getattr(msg, "time", None))
        lat, lon = _finite(msg.lat), _finite(msg.lon)
        if quality == 0 or lat is None or lon is None:
            # no position: keep the quality so that the gate sees the outage
            self.fix = GnssFix(t, utc or 0.0, math.nan, math.nan, math.nan, math.nan, 0, 0, math.nan)
            self.fix_count += 1
            if quality != 0:
                self._reject("GGA with a fix quality but no valid position")
            return 1
        if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0) or utc is None:
            self._reject("GGA position or time out of range")
            return 0
        x, y = self.frame.to_local(lon, lat)
        num_sv = msg.numSV if isinstance(msg.numSV, int) else 0
        hdop = _finite(msg.HDOP)
        self.fix = GnssFix(t, utc, lat, lon, float(x), float(y), quality, num_sv, hdop or math.nan)
        self.fix_count += 1
        return 1
