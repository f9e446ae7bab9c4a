"""The robot's servos through gpiozero: two continuous-rotation wheel servos and an SG90 pen.

A continuous-rotation servo turns at a speed set by its pulse width (1.5 ms: stopped, 1.0 and
2.0 ms: full speed either way), so a wheel speed is a gpiozero `Servo` value in -1..1, the wheel's
speed over its full speed. The servos have no encoders: the speeds reported as odometry are the
ones commanded (after clamping), an estimate that is as good as `full_speed_rad_s` is measured.
"""

from __future__ import annotations

from typing import Any

from gpiozero import AngularServo, Servo

from .settings import PiSettings


class ServoWheels:
    """The two wheels, in rad/s of each wheel, + forward (the interface of the protocol client)."""

    name = "gpiozero"

    def __init__(self, settings: PiSettings, pin_factory: Any = None) -> None:
        def servo(pin: int) -> Servo:
            return Servo(
                pin,
                initial_value=None,  # no pulses until driven: a servo that is not told to turn
                min_pulse_width=settings.min_pulse_ms / 1000.0,
                max_pulse_width=settings.max_pulse_ms / 1000.0,
                pin_factory=pin_factory,
            )

        self._settings = settings
        self.left = servo(settings.left_pin)
        try:
            self.right = servo(settings.right_pin)
        except Exception:
            self.left.close()
            raise
        self._speeds = (0.0, 0.0)

    def _value(self, omega: float, reversed_: bool, trim: float) -> float:
        full = self._settings.full_speed_rad_s
        value = max(-1.0, min(1.0, omega / full))
        return max(-1.0, min(1.0, (-value if reversed_ else value) + trim))

    def set_speeds(self, left: float, right: float) -> None:
        """Turn the wheels at `left` and `right` rad/s (clamped to the servos' full speed)."""
        s = self._settings
        full = s.full_speed_rad_s
        left = max(-full, min(full, left))
        right = max(-full, min(full, right))
        if left == 0.0 and right == 0.0:
            self.stop()
            return
        self.left.value = self._value(left, s.left_reversed, s.left_trim)
        self.right.value = self._value(right, s.right_reversed, s.right_trim)
        self._speeds = (left, right)

    def speeds(self) -> tuple[float, float]:
        """The commanded wheel speeds (rad/s): the odometry of a robot without encoders."""
        return self._speeds

    def stop(self) -> None:
        """Stop both wheels now: no pulses at all, which stops a continuous servo whatever its
        neutral point (a 1.5 ms pulse creeps on one that is not trimmed)."""
        self.left.detach()
        self.right.detach()
        self._speeds = (0.0, 0.0)

    def close(self) -> None:
        """Stop and release the pins."""
        self.stop()
        self.left.close()
        self.right.close()


class PenServo:
    """An SG90 (0-180 degrees over 0.5-2.5 ms pulses) that lifts and lowers the pen."""

    def __init__(self, settings: PiSettings, pin_factory: Any = None) -> None:
        self._settings = settings
        self.servo = AngularServo(
            settings.pen_pin,
            initial_angle=settings.pen_up_deg,  # start with the pen off the paper
            min_angle=0,
            max_angle=180,
            min_pulse_width=0.0005,
            max_pulse_width=0.0025,
            pin_factory=pin_factory,
        )
        self.down = False

    def set(self, down: bool) -> None:
        """Lower (`down`) or lift the pen; the servo holds the angle (the pen presses on)."""
        s = self._settings
        self.servo.angle = s.pen_down_deg if down else s.pen_up_deg
        self.down = down

    def close(self) -> None:
        """Lift the pen and release the pin."""
        self.set(False)
        self.servo.close()
