"""GNSS input: NMEA parsing (pynmeagps), fix gating on RTK quality, vehicle heading, serial/TCP sources."""
