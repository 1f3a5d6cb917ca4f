"""Millimetre-wave radars on CAN: the Continental ARS408 object list (driver and emulator)."""
