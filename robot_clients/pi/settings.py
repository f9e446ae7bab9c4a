"""The Pi client's settings: an INI file (`--config`), overridden by the command line.

Pins are BCM GPIO numbers. The defaults (wheels on GPIO 12 and 13, the two hardware PWM channels
of the 40-pin header, pen on GPIO 18) are this client's choice: no record of the seed robot's
wiring survives, so set yours under `[servos]`.
"""

from __future__ import annotations

import argparse
import configparser
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

GPIO_PINS = range(2, 28)  # BCM numbers of the 40-pin header's GPIOs


class SettingsError(ValueError):
    """A setting that is missing or out of range; the message names it."""


@dataclass(frozen=True)
class PiSettings:
    """Everything the Pi client needs to know; what the protocol client reads keeps its name."""

    server: str
    robot: str
    main_port: int = 18080
    token: str | None = None
    left_pin: int = 12
    right_pin: int = 13
    pen_pin: int = 18
    # The wheel speed at a servo value of 1 (full pulse): measure it (turns in 10 s x 2 pi / 10).
    full_speed_rad_s: float = 5.0
    left_reversed: bool = False
    right_reversed: bool = True  # mounted mirrored: forward is the other way round
    left_trim: float = 0.0  # added to the servo value: what makes a wheel stand at speed 0
    right_trim: float = 0.0
    min_pulse_ms: float = 1.0
    max_pulse_ms: float = 2.0
    pen_up_deg: float = 90.0
    pen_down_deg: float = 30.0
    odometry_hz: float = 20.0
    backoff_max_s: float = 5.0

    def __post_init__(self) -> None:
        if not self.server:
            raise SettingsError("server: missing (host name or address of the arena server)")
        if not self.robot or len(self.robot) > 64:
            raise SettingsError("robot: missing or longer than 64 characters")
        if not 1 <= self.main_port <= 65535:
            raise SettingsError(f"main_port: {self.main_port} is not a TCP port")
        pins = {"left_pin": self.left_pin, "right_pin": self.right_pin, "pen_pin": self.pen_pin}
        for name, pin in pins.items():
            if pin not in GPIO_PINS:
                raise SettingsError(f"{name}: {pin} is not a GPIO of the header (BCM 2..27)")
        if len(set(pins.values())) < 3:
            raise SettingsError(f"left_pin, right_pin and pen_pin must differ: {pins}")
        checks = (
            ("full_speed_rad_s", self.full_speed_rad_s, 0.1, 30.0),
            ("left_trim", self.left_trim, -0.5, 0.5),
            ("right_trim", self.right_trim, -0.5, 0.5),
            ("min_pulse_ms", self.min_pulse_ms, 0.4, 1.5),
            ("max_pulse_ms", self.max_pulse_ms, 1.5, 2.6),
            ("pen_up_deg", self.pen_up_deg, 0.0, 180.0),
            ("pen_down_deg", self.pen_down_deg, 0.0, 180.0),
            ("odometry_hz", self.odometry_hz, 10.0, 20.0),
            ("backoff_max_s", self.backoff_max_s, 0.1, 60.0),
        )
        for name, value, low, high in checks:
            if not (math.isfinite(value) and low <= value <= high):
                raise SettingsError(f"{name}: {value:g} is outside {low:g}..{high:g}")
        if self.min_pulse_ms >= self.max_pulse_ms:
            raise SettingsError("min_pulse_ms must be below max_pulse_ms")

    @property
    def max_speed_rad_s(self) -> float:
        """The fastest a wheel turns: commands are clamped to it."""
        return self.full_speed_rad_s


# INI section of every setting (its key is the field's name).
SECTIONS = {
    "server": "arena",
    "main_port": "arena",
    "robot": "arena",
    "token": "arena",
    "odometry_hz": "client",
    "backoff_max_s": "client",
}
TYPES = {f.name: f.type for f in fields(PiSettings)}
FLAGS = ("server", "main_port", "robot", "token", "left_pin", "right_pin", "pen_pin")


def _convert(name: str, text: str) -> object:
    kind = TYPES[name]
    try:
        if kind == "int":
            return int(text)
        if kind == "float":
            return float(text)
        if kind == "bool":
            return configparser.ConfigParser.BOOLEAN_STATES[text.strip().lower()]
    except (KeyError, ValueError):
        raise SettingsError(f"{name}: {text!r} is not a {kind}") from None
    return text or None if name == "token" else text


def read_ini(path: str) -> dict[str, object]:
    """The settings in an INI file, by field name; unknown sections and keys are errors."""
    parser = configparser.ConfigParser(interpolation=None)
    try:
        with open(path, encoding="utf-8") as handle:
            parser.read_file(handle, source=path)
    except (OSError, configparser.Error) as err:
        raise SettingsError(f"{path}: {err}") from None
    values: dict[str, object] = {}
    for section in parser.sections():
        for key, text in parser.items(section):
            if key not in TYPES or SECTIONS.get(key, "servos") != section:
                raise SettingsError(f"{path}: [{section}] {key} is not a known setting")
            values[key] = _convert(key, text)
    return values


def load_settings(argv: Sequence[str] | None = None) -> PiSettings:
    """Settings from `--config FILE`, overridden by the other command line options."""
    parser = argparse.ArgumentParser(
        prog="pi", description="Arena client for a Raspberry Pi servo robot."
    )
    parser.add_argument("--config", help="INI file with [arena], [servos] and [client]")
    for name in FLAGS:
        parser.add_argument("--" + name.replace("_", "-"), dest=name)
    args = parser.parse_args(argv)
    values = read_ini(args.config) if args.config else {}
    for name in FLAGS:
        given = getattr(args, name)
        if given is not None:
            values[name] = _convert(name, given)
    try:
        return PiSettings(**values)  # type: ignore[arg-type]
    except TypeError as err:
        raise SettingsError(str(err)) from None
