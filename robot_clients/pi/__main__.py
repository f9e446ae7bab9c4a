"""`python3 -m robot_clients.pi --config robot.ini` on the Raspberry Pi."""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence

from ..ev3.client import Ev3Client
from .servos import PenServo, ServoWheels
from .settings import SettingsError, load_settings

_LOGGER = logging.getLogger("pi")


def main(argv: Sequence[str] | None = None) -> int:
    """Load settings, open the servos and run the protocol client; exit 2 on bad settings."""
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    try:
        settings = load_settings(argv)
    except SettingsError as err:
        print(f"pi: {err}", file=sys.stderr)
        return 2
    try:
        wheels = ServoWheels(settings)
        pen = PenServo(settings)
    except Exception as err:  # gpiozero's pin factories raise their own errors (no GPIO, busy pin)
        print(f"pi: servos: {err}", file=sys.stderr)
        return 2
    _LOGGER.info(
        "%s: wheels on GPIO %d and %d, pen on GPIO %d, pins %s",
        settings.robot,
        settings.left_pin,
        settings.right_pin,
        settings.pen_pin,
        type(wheels.left.pin_factory).__name__,
    )
    client = Ev3Client(settings, wheels, log=_LOGGER.info, pen=pen)
    try:
        client.run()
    except KeyboardInterrupt:
        pass
    finally:
        wheels.close()
        pen.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
