"""The mower's motors: four traction drives, steering, cutting deck height and blade, behind one interface.

``MotorInterface`` is what the control loop uses; ``CanDrives`` drives the real CiA 402 drives over CAN,
``SimulatedDrives`` stands in for them in the simulator, and ``emulator.DriveEmulator`` emulates the drives on
a python-can bus for tests.
"""

from onboard_agent.motors.can_drives import CanDrives, parse_channel
from onboard_agent.motors.config import WHEEL_ORDER, DriveSpec, MotorConfig, Role, default_drives
from onboard_agent.motors.interface import (
    DeckHeightError,
    DriveStatus,
    MotorError,
    MotorInterface,
    MotorStatus,
)
from onboard_agent.motors.simulated import SimulatedDrives

__all__ = [
    "WHEEL_ORDER",
    "CanDrives",
    "DeckHeightError",
    "DriveSpec",
    "DriveStatus",
    "MotorConfig",
    "MotorError",
    "MotorInterface",
    "MotorStatus",
    "Role",
    "SimulatedDrives",
    "default_drives",
    "parse_channel",
]
