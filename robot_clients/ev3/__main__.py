"""`python3 -m ev3 --config robot.ini`: run the robot until interrupted."""

import sys

from .client import Ev3Client
from .motors import open_wheels
from .settings import SettingsError, load_settings


def main(argv=None):
    """Load settings, open the motors and run; exit 2 on bad settings."""
    try:
        settings = load_settings(argv)
    except SettingsError as err:
        sys.stderr.write("ev3: %s\n" % err)
        return 2
    try:
        wheels = open_wheels(settings.backend, settings.left_port, settings.right_port)
    except (RuntimeError, ImportError, OSError) as err:
        sys.stderr.write("ev3: motors: %s\n" % err)
        return 2

    def log(message):
        """Write a message to stderr, prefixed with the robot's name."""
        sys.stderr.write("ev3 %s: %s\n" % (settings.robot, message))

    client = Ev3Client(settings, wheels, log=log)
    try:
        client.run()
    except KeyboardInterrupt:
        pass
    finally:
        wheels.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
