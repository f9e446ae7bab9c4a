"""Simulated differential-drive robots speaking the real robot protocol over TCP."""

from .fleet import make_fleet, run_fleet
from .physics import DriveModel, WheelReading, read_wheels, step
from .robot import ReceivedCommand, SimRobot

__all__ = [
    "DriveModel",
    "ReceivedCommand",
    "SimRobot",
    "WheelReading",
    "make_fleet",
    "read_wheels",
    "run_fleet",
    "step",
]
