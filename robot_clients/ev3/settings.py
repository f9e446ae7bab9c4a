"""Client settings from an INI file and the command line (the command line wins)."""

import sys

from .compat import IS_MICROPYTHON

# CPython has both; Pybricks MicroPython has neither (and a micropython-lib argparse, where one
# is installed, lacks `choices` and `type`), so MicroPython always takes the small readers below.
argparse = None
configparser = None
if not IS_MICROPYTHON:
    try:
        import argparse
    except ImportError:
        argparse = None
    try:
        import configparser
    except ImportError:
        configparser = None

PORTS = ("A", "B", "C", "D")
BACKEND_NAMES = ("auto", "pybricks", "ev3dev2", "fake")


class SettingsError(ValueError):
    """A setting that is missing or out of range; the message names it."""


class Settings(object):
    """Everything the EV3 client needs to know."""

    def __init__(
        self,
        server,
        robot,
        main_port=18080,
        token=None,
        backend="auto",
        left_port="B",
        right_port="C",
        odometry_hz=20.0,
        max_speed_rad_s=15.0,
        backoff_max_s=5.0,
        pen_port=None,
        pen_down_deg=90.0,
    ):
        """Validate and keep the settings."""
        if not server:
            raise SettingsError("server: missing (host name or address of the arena server)")
        if not robot or len(robot) > 64:
            raise SettingsError("robot: missing or longer than 64 characters")
        if not 1 <= int(main_port) <= 65535:
            raise SettingsError("main_port: %s is not a TCP port" % main_port)
        if backend not in BACKEND_NAMES:
            choices = ", ".join(BACKEND_NAMES)
            raise SettingsError("backend: %r is not one of %s" % (backend, choices))
        for name, port in (("left", left_port), ("right", right_port)):
            if port not in PORTS:
                raise SettingsError("%s: motor port %r is not one of A, B, C, D" % (name, port))
        if left_port == right_port:
            raise SettingsError("left and right motors cannot share port %s" % left_port)
        pen_port = pen_port or None
        if pen_port is not None and pen_port not in PORTS:
            raise SettingsError("pen: motor port %r is not one of A, B, C, D" % pen_port)
        if pen_port in (left_port, right_port):
            raise SettingsError("the pen motor cannot share port %s with a wheel" % pen_port)
        if not -360.0 <= float(pen_down_deg) <= 360.0 or float(pen_down_deg) == 0.0:
            raise SettingsError("pen_down_deg: %s is outside -360..360 or 0" % pen_down_deg)
        if not 10.0 <= float(odometry_hz) <= 20.0:
            raise SettingsError("odometry_hz: %s is outside 10..20" % odometry_hz)
        if not 0.0 < float(max_speed_rad_s) <= 30.0:
            raise SettingsError("max_speed_rad_s: %s is outside 0..30" % max_speed_rad_s)
        self.server = server
        self.robot = robot
        self.main_port = int(main_port)
        self.token = token or None
        self.backend = backend
        self.left_port = left_port
        self.right_port = right_port
        self.odometry_hz = float(odometry_hz)
        self.max_speed_rad_s = float(max_speed_rad_s)
        self.backoff_max_s = float(backoff_max_s)
        self.pen_port = pen_port
        self.pen_down_deg = float(pen_down_deg)


INI_KEYS = (
    ("arena", "server", "server"),
    ("arena", "main_port", "main_port"),
    ("arena", "robot", "robot"),
    ("arena", "token", "token"),
    ("motors", "backend", "backend"),
    ("motors", "left", "left_port"),
    ("motors", "right", "right_port"),
    ("motors", "max_speed_rad_s", "max_speed_rad_s"),
    ("motors", "pen", "pen_port"),
    ("motors", "pen_down_deg", "pen_down_deg"),
    ("client", "odometry_hz", "odometry_hz"),
    ("client", "backoff_max_s", "backoff_max_s"),
)


# (option, attribute, conversion, help) of the command line; every one can also be in the INI.
OPTIONS = (
    ("--config", "config", str, "INI file with [arena], [motors] and [client]"),
    ("--server", "server", str, "arena server host"),
    ("--port", "main_port", int, "gateway main port (18080)"),
    ("--robot", "robot", str, "robot name as in arena.toml"),
    ("--token", "token", str, "shared token of this robot, if configured"),
    ("--backend", "backend", str, "motor library: " + ", ".join(BACKEND_NAMES) + " (auto)"),
    ("--left", "left_port", str, "left motor port, one of A B C D (B)"),
    ("--right", "right_port", str, "right motor port, one of A B C D (C)"),
    ("--pen", "pen_port", str, "pen motor port, one of A B C D (none: no pen)"),
    ("--odometry-hz", "odometry_hz", float, "10..20 (20)"),
)
USAGE = "usage: ev3 [--help] " + " ".join("[%s VALUE]" % flag for flag, _, _, _ in OPTIONS)


def build_parser():
    """The argparse command line (CPython only); every option can also come from the INI file."""
    parser = argparse.ArgumentParser(prog="ev3", description="Arena client for an EV3 robot.")
    choices = {"backend": BACKEND_NAMES, "left_port": PORTS, "right_port": PORTS, "pen_port": PORTS}
    for flag, dest, convert, text in OPTIONS:
        kwargs = {"dest": dest, "help": text}
        if convert is not str:
            kwargs["type"] = convert
        if dest in choices:
            kwargs["choices"] = choices[dest]
        parser.add_argument(flag, **kwargs)
    return parser


class Arguments(object):
    """Parsed options, one attribute per OPTIONS entry (None when not given)."""

    def __init__(self):
        """All options unset."""
        for _, dest, _, _ in OPTIONS:
            setattr(self, dest, None)


def simple_parse(argv, out=None):
    """Parse `--name VALUE` and `--name=VALUE` without argparse; --help prints and exits 0."""
    args = Arguments()
    flags = {}
    for flag, dest, convert, _ in OPTIONS:
        flags[flag] = (dest, convert)
    index = 0
    while index < len(argv):
        item = argv[index]
        index += 1
        if item in ("-h", "--help"):
            lines = [USAGE, "", "Arena client for an EV3 robot.", ""]
            for flag, _, _, text in OPTIONS:
                lines.append("  %-14s %s" % (flag, text))
            (out or write_out)("\n".join(lines) + "\n")
            raise SystemExit(0)
        if "=" in item and item.startswith("--"):
            flag, value = item.split("=", 1)
        else:
            flag, value = item, None
        if flag not in flags:
            raise SettingsError("unknown argument %r (%s)" % (item, USAGE))
        if value is None:
            if index >= len(argv):
                raise SettingsError("%s needs a value" % flag)
            value = argv[index]
            index += 1
        dest, convert = flags[flag]
        try:
            setattr(args, dest, convert(value))
        except ValueError:
            raise SettingsError("%s: %r is not a number" % (flag, value))
    return args


def write_out(text):
    """Print help text to stdout."""
    print(text, end="")


def parse_ini_text(text, path="robot.ini"):
    """{(section, key): value} from INI text, like configparser: `key = value` or `key: value`,
    whole-line `;` and `#` comments, keys lower-cased, duplicates and stray lines are errors."""
    found = {}
    section = None
    number = 0
    for raw in text.split("\n"):
        number += 1
        line = raw.strip()
        if not line or line[0] in "#;":
            continue
        if line[0] == "[":
            if not line.endswith("]") or len(line) < 3:
                raise SettingsError("%s, line %d: bad section header %r" % (path, number, line))
            section = line[1:-1].strip()
            continue
        cut = -1
        for mark in "=:":
            place = line.find(mark)
            if place > 0 and (cut < 0 or place < cut):
                cut = place
        if cut < 0:
            raise SettingsError("%s, line %d: expected key = value, got %r" % (path, number, line))
        if section is None:
            raise SettingsError("%s, line %d: %r is before any [section]" % (path, number, line))
        key = line[:cut].strip().lower()
        if (section, key) in found:
            raise SettingsError("%s, line %d: [%s] %s is set twice" % (path, number, section, key))
        found[(section, key)] = line[cut + 1:].strip()
    return found


def _ini_pairs(path):
    """{(section, key): value} of an INI file, through configparser when there is one."""
    try:
        with open(path) as handle:
            text = handle.read()
    except OSError as err:
        raise SettingsError("%s: %s" % (path, err))
    if configparser is None:
        return parse_ini_text(text, path)
    parser = configparser.ConfigParser()
    try:
        parser.read_string(text, source=path)
    except configparser.Error as err:
        raise SettingsError("%s: %s" % (path, err))
    found = {}
    for section in parser.sections():
        for key in parser[section]:
            found[(section, key)] = parser.get(section, key).strip()
    return found


def read_ini(path):
    """The settings found in an INI file, as keyword arguments of Settings."""
    pairs = _ini_pairs(path)
    known = set((section, key) for section, key, _ in INI_KEYS)
    for section, key in sorted(pairs):
        if (section, key) not in known:
            raise SettingsError("%s: [%s] %s is not a known setting" % (path, section, key))
    values = {}
    for section, key, name in INI_KEYS:
        if (section, key) in pairs:
            values[name] = pairs[(section, key)]
    return values


def load_settings(argv=None):
    """Settings from `--config FILE` overridden by the other command line options."""
    if argv is None:
        argv = sys.argv[1:]
    if argparse is not None:
        args = build_parser().parse_args(argv)
    else:
        args = simple_parse(list(argv))
    values = read_ini(args.config) if args.config else {}
    for name in ("server", "main_port", "robot", "token", "backend", "left_port", "right_port",
                 "odometry_hz", "pen_port"):
        value = getattr(args, name)
        if value is not None:
            values[name] = value
    try:
        return Settings(**values)
    except TypeError as err:
        raise SettingsError(str(err))
    except ValueError as err:
        if isinstance(err, SettingsError):
            raise
        raise SettingsError("bad number: %s" % err)
