"""`python3 -m ev3 --config robot.ini` (CPython) or `pybricks-micropython -m ev3 --config robot.ini`."""

import sys

from .client import Ev3Client
from .compat import CLOCK_NAME, IMPLEMENTATION, write_err
from .motors import open_pen, open_wheels
from .settings import SettingsError, argparse, configparser, load_settings


def main(argv=None):
    """Load settings, open the motors and run; exit 2 on bad settings."""
    try:
        settings = load_settings(argv)
    except SettingsError as err:
        write_err("ev3: %s\n" % err)
        return 2
    try:
        wheels = open_wheels(settings.backend, settings.left_port, settings.right_port)
        pen = open_pen(settings.backend, settings.pen_port, settings.pen_down_deg)
    except (RuntimeError, ImportError, OSError) as err:
        write_err("ev3: motors: %s\n" % err)
        return 2

    def log(message):
        """Write a message to stderr, prefixed with the robot's name."""
        write_err("ev3 %s: %s\n" % (settings.robot, message))

    log("%s, clock %s, arguments %s, ini %s, motors %s" % (
        IMPLEMENTATION, CLOCK_NAME, "argparse" if argparse else "simple",
        "configparser" if configparser else "simple", wheels.name))
    if pen is not None:
        log("pen on port %s, down at %g degrees" % (settings.pen_port, settings.pen_down_deg))
    client = Ev3Client(settings, wheels, log=log, pen=pen)
    try:
        client.run()
    except KeyboardInterrupt:
        pass
    finally:
        wheels.stop()
        if pen is not None:
            pen.set(False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
