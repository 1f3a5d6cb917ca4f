"""Simulator: a kinematic-bicycle vehicle and a GNSS receiver that emits NMEA, run faster than real time."""
