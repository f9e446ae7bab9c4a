"""Simulated differential-drive robots speaking the real robot protocol over TCP."""

from robot_clients.sim.fleet import make_fleet, run_fleet
from robot_clients.sim.physics import DriveModel, WheelReading, step
from robot_clients.sim.robot import ReceivedCommand, SimRobot

__all__ = [
    "DriveModel",
    "ReceivedCommand",
    "SimRobot",
    "WheelReading",
    "make_fleet",
    "run_fleet",
    "step",
]
