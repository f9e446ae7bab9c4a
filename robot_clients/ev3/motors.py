"""Wheel motors behind one small interface: Pybricks, python-ev3dev2, or a fake for tests."""

import math

DEG_PER_RAD = 180.0 / math.pi


class Wheels(object):
    """Two drive motors. Speeds are wheel angular speeds in rad/s, + is forward."""

    name = "abstract"

    def set_speeds(self, left, right):
        """Run the wheels at `left` and `right` rad/s until told otherwise."""
        raise NotImplementedError

    def speeds(self):
        """The measured wheel speeds (rad/s) from the tachometers, as (left, right)."""
        raise NotImplementedError

    def stop(self):
        """Stop both wheels now."""
        raise NotImplementedError


class PybricksWheels(Wheels):
    """`pybricks.ev3devices.Motor` on two ports; Pybricks speaks degrees per second."""

    name = "pybricks"

    def __init__(self, left_port, right_port):
        """Open the motors on ports like "B" and "C"."""
        from pybricks.ev3devices import Motor
        from pybricks.parameters import Port

        self.left = Motor(getattr(Port, left_port))
        self.right = Motor(getattr(Port, right_port))

    def set_speeds(self, left, right):
        """Run both motors at the given rad/s (whole degrees per second, as Pybricks takes)."""
        self.left.run(int(round(left * DEG_PER_RAD)))
        self.right.run(int(round(right * DEG_PER_RAD)))

    def speeds(self):
        """Tachometer speeds in rad/s."""
        return self.left.speed() / DEG_PER_RAD, self.right.speed() / DEG_PER_RAD

    def stop(self):
        """Coast both motors."""
        self.left.stop()
        self.right.stop()


class Ev3dev2Wheels(Wheels):
    """python-ev3dev2 `LargeMotor`s; ev3dev speaks tacho counts per second."""

    name = "ev3dev2"

    def __init__(self, left_port, right_port):
        """Open the motors on ports like "B" and "C" (OUTPUT_B, OUTPUT_C)."""
        from ev3dev2 import motor

        self.left = motor.LargeMotor(getattr(motor, "OUTPUT_" + left_port))
        self.right = motor.LargeMotor(getattr(motor, "OUTPUT_" + right_port))

    def _counts(self, motor, rad_s):
        """Convert rad/s to the motor's tacho counts per second, capped at its top speed."""
        counts = rad_s / (2.0 * math.pi) * motor.count_per_rot
        top = motor.max_speed
        return int(max(-top, min(top, counts)))

    def set_speeds(self, left, right):
        """Run both motors at the given rad/s (clamped to the motor's maximum)."""
        self.left.run_forever(speed_sp=self._counts(self.left, left))
        self.right.run_forever(speed_sp=self._counts(self.right, right))

    def speeds(self):
        """Tachometer speeds in rad/s."""
        return (
            self.left.speed * 2.0 * math.pi / self.left.count_per_rot,
            self.right.speed * 2.0 * math.pi / self.right.count_per_rot,
        )

    def stop(self):
        """Coast both motors."""
        self.left.stop(stop_action="coast")
        self.right.stop(stop_action="coast")


class FakeWheels(Wheels):
    """Motors for tests and dry runs: the tachometers read back what was commanded."""

    name = "fake"

    def __init__(self, left_port="B", right_port="C"):
        """Create stopped fake motors (the ports are only remembered)."""
        self.ports = (left_port, right_port)
        self.commanded = (0.0, 0.0)
        self.history = []
        self.stops = 0

    def set_speeds(self, left, right):
        """Remember the command."""
        self.commanded = (left, right)
        self.history.append(self.commanded)

    def speeds(self):
        """What was last commanded."""
        return self.commanded

    def stop(self):
        """Zero the speeds and count the stop."""
        self.commanded = (0.0, 0.0)
        self.stops += 1


class Pen(object):
    """A pen lifted and lowered by a motor turning to a fixed angle (0 is up)."""

    name = "abstract"

    def set(self, down):
        """Lower (True) or lift (False) the pen, without waiting for the motor."""
        raise NotImplementedError


class PybricksPen(Pen):
    """A Pybricks motor holding the pen at 0 (up) or `down_deg`."""

    name = "pybricks"

    def __init__(self, port, down_deg):
        """Open the pen motor on a port like "A"; its angle now counts as up."""
        from pybricks.ev3devices import Motor
        from pybricks.parameters import Port

        self.motor = Motor(getattr(Port, port))
        self.motor.reset_angle(0)
        self.down_deg = down_deg

    def set(self, down):
        """Turn to the down or up angle and hold it there."""
        self.motor.run_target(PEN_SPEED_DEG_S, self.down_deg if down else 0, wait=False)


class Ev3dev2Pen(Pen):
    """A python-ev3dev2 `MediumMotor` run to the down or up position."""

    name = "ev3dev2"

    def __init__(self, port, down_deg):
        """Open the pen motor on a port like "A" (OUTPUT_A); its position now counts as up."""
        from ev3dev2 import motor

        self.motor = motor.MediumMotor(getattr(motor, "OUTPUT_" + port))
        self.motor.position = 0
        self.down_deg = down_deg

    def set(self, down):
        """Run to the down or up position and hold it there."""
        counts = self.motor.count_per_rot / 360.0
        target = int(round((self.down_deg if down else 0.0) * counts))
        speed = int(PEN_SPEED_DEG_S * counts)
        self.motor.run_to_abs_pos(position_sp=target, speed_sp=speed, stop_action="hold")


class FakePen(Pen):
    """A pen for tests and dry runs: remembers every command."""

    name = "fake"

    def __init__(self, port="A", down_deg=90.0):
        """An up pen."""
        self.port = port
        self.down_deg = down_deg
        self.history = []

    def set(self, down):
        """Remember the command."""
        self.history.append(bool(down))


PEN_SPEED_DEG_S = 360
BACKENDS = {"pybricks": PybricksWheels, "ev3dev2": Ev3dev2Wheels, "fake": FakeWheels}
PENS = {"pybricks": PybricksPen, "ev3dev2": Ev3dev2Pen, "fake": FakePen}


def open_pen(backend, port, down_deg):
    """The pen motor of `backend` on `port`, or None when the robot has no pen."""
    if port is None:
        return None
    if backend != "auto":
        return PENS[backend](port, down_deg)
    errors = []
    for name in ("pybricks", "ev3dev2"):
        try:
            return PENS[name](port, down_deg)
        except ImportError as err:
            errors.append("%s: %s" % (name, err))
    raise RuntimeError("no motor library found for the pen (" + "; ".join(errors) + ")")


def open_wheels(backend, left_port, right_port):
    """The wheels of `backend`; "auto" tries Pybricks, then python-ev3dev2."""
    if backend != "auto":
        return BACKENDS[backend](left_port, right_port)
    errors = []
    for name in ("pybricks", "ev3dev2"):
        try:
            return BACKENDS[name](left_port, right_port)
        except ImportError as err:
            errors.append("%s: %s" % (name, err))
    raise RuntimeError("no motor library found (" + "; ".join(errors) + ")")
