"""Client settings from an INI file and the command line (the command line wins)."""

import argparse

try:
    import configparser
except ImportError:  # pragma: no cover - Python 2 is not supported, but fail clearly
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


def build_parser():
    """The command line; every option can also come from the INI file."""
    parser = argparse.ArgumentParser(prog="ev3", description="Arena client for an EV3 robot.")
    parser.add_argument("--config", help="INI file with [arena], [motors] and [client]")
    parser.add_argument("--server", help="arena server host")
    parser.add_argument("--port", type=int, dest="main_port", help="gateway main port (18080)")
    parser.add_argument("--robot", help="robot name as in arena.toml")
    parser.add_argument("--token", help="shared token of this robot, if configured")
    parser.add_argument("--backend", choices=BACKEND_NAMES, help="motor library (auto)")
    parser.add_argument("--left", dest="left_port", choices=PORTS, help="left motor port (B)")
    parser.add_argument("--right", dest="right_port", choices=PORTS, help="right motor port (C)")
    parser.add_argument("--odometry-hz", type=float, dest="odometry_hz", help="10..20 (20)")
    return parser


INI_KEYS = (
    ("arena", "server", "server"),
    ("arena", "main_port", "main_port"),
    ("arena", "robot", "robot"),
    ("arena", "token", "token"),
    ("motors", "backend", "backend"),
    ("motors", "left", "left_port"),
    ("motors", "right", "right_port"),
    ("motors", "max_speed_rad_s", "max_speed_rad_s"),
    ("client", "odometry_hz", "odometry_hz"),
    ("client", "backoff_max_s", "backoff_max_s"),
)


def read_ini(path):
    """The settings found in an INI file, as keyword arguments of Settings."""
    parser = configparser.ConfigParser()
    try:
        with open(path) as handle:
            parser.read_file(handle)
    except (OSError, configparser.Error) as err:
        raise SettingsError("%s: %s" % (path, err)) from None
    known = set((section, key) for section, key, _ in INI_KEYS)
    for section in parser.sections():
        for key in parser[section]:
            if (section, key) not in known:
                raise SettingsError("%s: [%s] %s is not a known setting" % (path, section, key))
    values = {}
    for section, key, name in INI_KEYS:
        if parser.has_option(section, key):
            values[name] = parser.get(section, key).strip()
    return values


def load_settings(argv=None):
    """Settings from `--config FILE` overridden by the other command line options."""
    args = build_parser().parse_args(argv)
    values = read_ini(args.config) if args.config else {}
    for name in ("server", "main_port", "robot", "token", "backend", "left_port", "right_port",
                 "odometry_hz"):
        value = getattr(args, name)
        if value is not None:
            values[name] = value
    try:
        return Settings(**values)
    except TypeError as err:
        raise SettingsError(str(err)) from None
    except ValueError as err:
        if isinstance(err, SettingsError):
            raise
        raise SettingsError("bad number: %s" % err) from None
