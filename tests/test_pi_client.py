"""The Raspberry Pi client: settings, servo pulses on gpiozero's mock pins, the real gateway."""

from __future__ import annotations

import pytest
from gpiozero.pins.mock import MockFactory, MockPWMPin

from arena.robots.gateway import RobotGateway
from arena_robot_clients.ev3.client import Ev3Client
from arena_robot_clients.pi.__main__ import main
from arena_robot_clients.pi.servos import PenServo, ServoWheels
from arena_robot_clients.pi.settings import PiSettings, SettingsError, load_settings
from tests.polling import eventually
from tests.robots_kit import ClientThread, make_config

EXAMPLE = "robot_clients/pi/robot.ini.example"


@pytest.fixture
def pins():
    factory = MockFactory(pin_class=MockPWMPin)
    yield factory
    factory.reset()


def pulse_ms(factory: MockFactory, gpio: int) -> float:
    """The pulse width a pin sends now (0: no pulses)."""
    pin = factory.pin(gpio)
    if not pin.frequency:
        return 0.0
    return pin.state / pin.frequency * 1000.0


def test_settings_from_the_example_ini_and_the_command_line(tmp_path):
    settings = load_settings(["--config", EXAMPLE, "--robot", "pi7", "--pen-pin", "21"])
    assert (settings.server, settings.main_port, settings.robot) == ("192.168.0.100", 18080, "pi7")
    assert (settings.left_pin, settings.right_pin, settings.pen_pin) == (12, 13, 21)
    assert settings.right_reversed and not settings.left_reversed
    assert settings.token == "change-me-drawer-7Hq2p"
    ini = tmp_path / "robot.ini"
    for text, error in (
        (
            "[arena]\nserver = h\nrobot = r\n[servos]\nspeed = 3\n",
            r"\[servos\] speed is not a known",
        ),
        ("[servos]\nserver = h\n", r"\[servos\] server is not a known setting"),
        ("[arena]\nserver = h\nrobot = r\n[servos]\nleft_pin = one\n", "left_pin: 'one' is not"),
        ("[arena]\nserver = h\nrobot = r\n[servos]\npen_pin = 12\n", "must differ"),
        ("[arena]\nserver = h\nrobot = r\n[servos]\nleft_pin = 40\n", "left_pin: 40 is not a GPIO"),
        ("[arena]\nserver = h\nrobot = r\n[servos]\nright_reversed = maybe\n", "not a bool"),
        ("[arena]\nserver = h\nrobot = r\n[servos]\nfull_speed_rad_s = nan\n", "full_speed"),
        ("[arena]\nrobot = r\n", "missing 1 required positional argument: 'server'"),
        ("not an ini", "robot.ini"),
    ):
        ini.write_text(text)
        with pytest.raises(SettingsError, match=error):
            load_settings(["--config", str(ini)])


def test_wheel_speeds_become_servo_pulses_and_stop_sends_none(pins):
    wheels = ServoWheels(PiSettings("h", "r", full_speed_rad_s=5.0), pin_factory=pins)
    try:
        assert pulse_ms(pins, 12) == 0.0 and pulse_ms(pins, 13) == 0.0  # silent until driven
        wheels.set_speeds(2.5, 2.5)  # half speed forward
        assert pulse_ms(pins, 12) == pytest.approx(1.75)
        assert pulse_ms(pins, 13) == pytest.approx(1.25)  # the mirrored servo turns the other way
        assert wheels.speeds() == (2.5, 2.5)
        wheels.set_speeds(-9.0, 5.0)  # beyond full speed: clamped, and reported clamped
        assert pulse_ms(pins, 12) == pytest.approx(1.0)
        assert pulse_ms(pins, 13) == pytest.approx(1.0)
        assert wheels.speeds() == (-5.0, 5.0)
        wheels.stop()
        assert pulse_ms(pins, 12) == 0.0 and pulse_ms(pins, 13) == 0.0
        assert wheels.speeds() == (0.0, 0.0)
    finally:
        wheels.close()
    trimmed = ServoWheels(PiSettings("h", "r", left_trim=0.04), pin_factory=pins)
    try:
        trimmed.set_speeds(0.0, 1.0)  # zero on one wheel is its trimmed neutral, not silence
        assert pulse_ms(pins, 12) == pytest.approx(1.52)
        trimmed.set_speeds(0.0, 0.0)
        assert pulse_ms(pins, 12) == 0.0
    finally:
        trimmed.close()


def test_pen_servo_angles(pins):
    pen = PenServo(PiSettings("h", "r", pen_up_deg=90.0, pen_down_deg=30.0), pin_factory=pins)
    assert pulse_ms(pins, 18) == pytest.approx(1.5)  # up from the start
    pen.set(True)
    assert pulse_ms(pins, 18) == pytest.approx(0.5 + 2.0 * 30 / 180)
    pen.set(False)
    assert pulse_ms(pins, 18) == pytest.approx(1.5)
    pen.close()


class _RecordedPen(PenServo):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.history: list[bool] = []

    def set(self, down: bool) -> None:
        super().set(down)
        self.history.append(down)


class _PiRobot(ClientThread):
    """The Pi client (its servos on mock pins) in its own thread: it is blocking code."""

    def __init__(self, config, name: str, pins: MockFactory) -> None:
        self.settings = PiSettings(
            "127.0.0.1", name, main_port=config.gateway.main_port, backoff_max_s=0.4
        )
        self.wheels = ServoWheels(self.settings, pin_factory=pins)
        self.pen = _RecordedPen(self.settings, pin_factory=pins)
        super().__init__(Ev3Client(self.settings, self.wheels, pen=self.pen))

    def __exit__(self, *exc: object) -> None:
        super().__exit__(*exc)
        self.wheels.close()
        self.pen.close()


async def test_pi_client_against_the_real_gateway(pins):
    config = make_config(["drawer"], pool_size=2)
    odometry = []
    gateway = RobotGateway(config, odometry.append, lambda state: None)
    await gateway.start()
    try:
        with _PiRobot(config, "drawer", pins) as robot:
            await eventually(lambda: gateway.links["drawer"].connected, timeout_s=20)
            assert gateway.drive("drawer", 2.5, -1.0, ttl_s=0.3)
            await eventually(lambda: pulse_ms(pins, 12) == pytest.approx(1.75))
            assert pulse_ms(pins, 13) == pytest.approx(1.6)  # -1/5 mirrored
            # Odometry from the commanded speeds, as the robot has no encoders.
            await eventually(lambda: any(s.omega_left == 2.5 for s in odometry))
            assert any(s.omega_right == -1.0 for s in odometry)
            await eventually(lambda: pulse_ms(pins, 12) == 0.0, timeout_s=20)  # the ttl ran out
            assert pulse_ms(pins, 13) == 0.0 and robot.wheels.speeds() == (0.0, 0.0)
            gateway.pen("drawer", True)
            await eventually(lambda: pulse_ms(pins, 18) == pytest.approx(0.5 + 2.0 * 30 / 180))
            # The link drops: the pen goes up, the client reconnects and is sent the pen again.
            assert gateway.disconnect("drawer", "test drops it")
            await eventually(lambda: robot.client.connects == 2, timeout_s=20)
            await eventually(lambda: robot.pen.down)
            assert robot.pen.history == [True, False, True]
            gateway.drive("drawer", 5.0, 5.0, ttl_s=2.0)
            await eventually(lambda: pulse_ms(pins, 12) == pytest.approx(2.0))
            await gateway.stop()  # shutdown: the robot is told to stop
            await eventually(lambda: pulse_ms(pins, 12) == 0.0, timeout_s=20)
    finally:
        await gateway.stop()


def test_main_refuses_bad_settings_with_exit_2(capsys):
    assert main(["--server", "h"]) == 2
    assert "pi: " in capsys.readouterr().err
