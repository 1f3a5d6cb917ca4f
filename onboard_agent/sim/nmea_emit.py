"""Writing NMEA 0183 sentences as a survey-grade RTK receiver does (high-precision GGA).

Latitude and longitude carry 8 decimals of minutes (1.9e-5 m), not the 4 decimals (18 cm) of the minimal form.
"""

from __future__ import annotations

import math

TALKER = "GN"


def checksum(body: str) -> str:
    c = 0
    for ch in body.encode("ascii"):
        c ^= ch
    return f"{c:02X}"


def sentence(body: str) -> bytes:
    return f"${body}*{checksum(body)}\r\n".encode("ascii")


def _utc(seconds_of_day: float) -> str:
    cs = round(seconds_of_day * 100) % (86400 * 100)
    h, rem = divmod(cs, 360000)
    m, rem = divmod(rem, 6000)
    s, c = divmod(rem, 100)
    return f"{h:02d}{m:02d}{s:02d}.{c:02d}"


def _dmm(value: float, deg_width: int, hemispheres: str, decimals: int = 8) -> str:
    """Degrees as (d)ddmm.mmmmmmmm plus hemisphere letter."""
    hemi = hemispheres[0] if value >= 0 else hemispheres[1]
    a = abs(value)
    deg = int(a)
    minutes = round((a - deg) * 60.0, decimals)
    if minutes >= 60.0:
        deg, minutes = deg + 1, 0.0
    return f"{deg:0{deg_width}d}{minutes:0{3 + decimals}.{decimals}f},{hemi}"


def _lat(lat: float) -> str:
    return _dmm(lat, 2, "NS")


def _lon(lon: float) -> str:
    return _dmm(lon, 3, "EW")


def gga(
    utc_s: float,
    lat: float,
    lon: float,
    quality: int,
    num_sv: int = 18,
    hdop: float = 0.7,
    alt: float = 50.0,
    diff_age: float = 1.0,
) -> bytes:
    if quality == 0 or not (math.isfinite(lat) and math.isfinite(lon)):
        return sentence(f"{TALKER}GGA,{_utc(utc_s)},,,,,0,00,,,M,,M,,")
    return sentence(
        f"{TALKER}GGA,{_utc(utc_s)},{_lat(lat)},{_lon(lon)},{quality},{num_sv:02d},{hdop:.1f},"
        f"{alt:.3f},M,47.000,M,{diff_age:.1f},0000"
    )


def pashr(
    utc_s: float, heading_deg: float, roll_deg: float, pitch_deg: float, accuracy_deg: float = 0.05
) -> bytes:
    """Attitude from the receiver's IMU: true heading, roll (right side down positive) and pitch (bow up
    positive), degrees, with their accuracies; GNSS quality 2 (RTK fixed), IMU aligned."""
    return sentence(
        f"PASHR,{_utc(utc_s)},{heading_deg % 360.0:.2f},T,{roll_deg:.3f},{pitch_deg:.3f},,"
        f"{accuracy_deg:.3f},{accuracy_deg:.3f},{accuracy_deg:.3f},2,1"
    )


def hdt(heading_deg: float) -> bytes:
    return sentence(f"{TALKER}HDT,{heading_deg % 360.0:.3f},T")


def rmc(
    utc_s: float,
    lat: float,
    lon: float,
    speed_mps: float,
    cog_deg: float,
    date: str = "010626",
    valid: bool = True,
    mode: str = "R",
) -> bytes:
    knots = abs(speed_mps) * 3600.0 / 1852.0
    return sentence(
        f"{TALKER}RMC,{_utc(utc_s)},{'A' if valid else 'V'},{_lat(lat)},{_lon(lon)},{knots:.3f},"
        f"{cog_deg % 360.0:.2f},{date},,,{mode},V"
    )


def vtg(speed_mps: float, cog_deg: float, mode: str = "R") -> bytes:
    knots = abs(speed_mps) * 3600.0 / 1852.0
    return sentence(f"{TALKER}VTG,{cog_deg % 360.0:.2f},T,,M,{knots:.3f},N,{knots * 1.852:.3f},K,{mode}")


def gst(utc_s: float, std_m: float) -> bytes:
    return sentence(
        f"{TALKER}GST,{_utc(utc_s)},{std_m:.3f},{std_m:.3f},{std_m:.3f},0.0,{std_m:.3f},{std_m:.3f},"
        f"{2 * std_m:.3f}"
    )
