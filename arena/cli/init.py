"""`arena init DIR`: a commented arena.toml for one IP Webcam camera and two robots, ready to serve.

The file starts as it is: the camera that is not mounted yet is a status (`connecting`,
`offline`) on the console, not an error, and the robots are waited for. `--systemd` also writes
a unit that runs `arena serve` on it, restarts it on failure and stops it with SIGTERM.
"""

from __future__ import annotations

import argparse
import dataclasses
import getpass
import os
import secrets
import shlex
import string
import sys
from pathlib import Path

from arena.cli.private import write_private
from arena.config import ConfigError
from arena.config.tls import CA_FILE, CERT_FILE, KEY_FILE, TlsFiles

CONFIG_NAME = "arena.toml"
UNIT_NAME = "arena.service"
TLS_DIR = "tls"
DEFAULT_CAMERA = "http://192.168.1.50:8080/video"
# Exit codes of `arena serve` that a restart cannot fix: 2 is a bad config or argument.
NO_RESTART_EXIT_CODES = (2,)


@dataclasses.dataclass(frozen=True)
class SiteOptions:
    """What `arena init` writes."""

    folder: Path
    camera_url: str = DEFAULT_CAMERA
    port: int = 8080
    force: bool = False
    systemd: bool = False
    # HTTPS: a certificate for this machine under tls/ and [server] tls_cert / tls_key set.
    tls: bool = False


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `init` subcommand."""
    parser = subparsers.add_parser(
        "init", help="write a commented arena.toml (one IP Webcam camera, two robots, a game)"
    )
    parser.add_argument("dir", help="folder to write arena.toml into (made if missing)")
    parser.add_argument(
        "--camera",
        default=DEFAULT_CAMERA,
        help=f"the overhead phone's IP Webcam video URL (default: {DEFAULT_CAMERA})",
    )
    parser.add_argument("--port", type=int, default=8080, help="HTTP port (default: 8080)")
    parser.add_argument("--force", action="store_true", help="overwrite files that exist")
    parser.add_argument(
        "--systemd", action="store_true", help=f"also write {UNIT_NAME}, a systemd unit"
    )
    parser.add_argument(
        "--tls",
        action="store_true",
        help=f"serve HTTPS: a certificate for this machine's names and addresses in {TLS_DIR}/",
    )
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the files, then say what they are and what to do next."""
    options = SiteOptions(
        folder=Path(args.dir).resolve(),
        camera_url=args.camera,
        port=args.port,
        force=args.force,
        systemd=args.systemd,
        tls=args.tls,
    )
    written, password = write_site(options)
    for path in written:
        print(f"wrote {path}")
    config = options.folder / CONFIG_NAME
    # Printed once, here, as `arena demo` does; it is in arena.toml (mode 600) and nowhere else.
    print(f"operator password: {password} (in {config}, [operator] password)")
    if options.tls:
        ca = options.folder / TLS_DIR / CA_FILE
        print(f"HTTPS: players open https://<this machine>:{options.port}/; install {ca} on")
        print("  a phone once (as a CA certificate) and its browser trusts the server")
    print("next: set the camera's URL and each robot's marker and wheels in it, then")
    print(f"  {shlex.join(serve_command(config))}")
    if options.systemd:
        unit = options.folder / UNIT_NAME
        print(f"as a service: sudo cp {shlex.quote(str(unit))} /etc/systemd/system/")
        print(f"  sudo systemctl daemon-reload && sudo systemctl enable --now {UNIT_NAME}")
    return 0


def write_site(options: SiteOptions) -> tuple[list[Path], str]:
    """Write arena.toml (and the unit); return the paths and the operator password made.

    Refuses, touching nothing, when a file to write exists and `force` is not set.
    """
    if not options.camera_url.startswith(("http://", "https://")):
        raise ConfigError(f"--camera: {options.camera_url!r} is not an http:// or https:// URL")
    if not 1 <= options.port <= 65535:
        raise ConfigError(f"--port: {options.port} is outside 1..65535")
    config = options.folder / CONFIG_NAME
    targets = [config] + ([options.folder / UNIT_NAME] if options.systemd else [])
    tls_dir = options.folder / TLS_DIR
    if options.tls:
        targets += dataclasses.astuple(TlsFiles.in_folder(tls_dir))
    existing = [path for path in targets if path.exists()]
    if existing and not options.force:
        names = ", ".join(str(path) for path in existing)
        raise ConfigError(f"{names}: exists (arena init --force overwrites it)")
    if options.folder.exists() and not options.folder.is_dir():
        raise ConfigError(f"{options.folder}: is not a folder")
    password = secrets.token_urlsafe(12)
    # Everything is rendered (and so checked) before the first byte is written.
    texts = {config: render_config(options, password)}
    if options.systemd:
        texts[options.folder / UNIT_NAME] = render_unit(config, user=_service_user())
    options.folder.mkdir(parents=True, exist_ok=True)
    # arena.toml holds the operator password and the robots' tokens: its owner's alone.
    written = []
    if options.tls:
        # Imported when used: it loads cryptography.
        from arena.cli.selfsigned import write_machine_certificate

        files = write_machine_certificate(tls_dir)
        written += [files.cert, files.key, files.ca]
    write_private(config, texts.pop(config))
    written.insert(0, config)
    for path, text in texts.items():
        path.write_text(text, encoding="utf-8")
        written.append(path)
    return written, password


def serve_command(config: Path) -> list[str]:
    """The command line that serves `config` with this installation's interpreter."""
    return [sys.executable, "-m", "arena", "serve", "--config", str(config)]


def render_config(options: SiteOptions, password: str) -> str:
    """The commented arena.toml text."""
    return string.Template(_CONFIG).substitute(
        camera=_toml_string(options.camera_url),
        port=options.port,
        scheme="https" if options.tls else "http",
        tls=(_TLS_KEYS if options.tls else _TLS_COMMENT).rstrip("\n"),
        password=_toml_string(password),
        token1=_toml_string(secrets.token_urlsafe(16)),
        token2=_toml_string(secrets.token_urlsafe(16)),
    )


def render_unit(config: Path, user: str | None) -> str:
    """A systemd unit running `arena serve` on `config`."""
    return string.Template(_UNIT).substitute(
        folder=_unit_path(config.parent),
        exec_start=" ".join(_unit_word(word) for word in serve_command(config)),
        user=f"User={user}\n" if user else "",
        no_restart=" ".join(str(code) for code in NO_RESTART_EXIT_CODES),
    )


def _service_user() -> str | None:
    """The user the service runs as: whoever ran `arena init`, or none (root) for root."""
    if os.geteuid() == 0:
        return None
    return getpass.getuser()


def _toml_string(value: str) -> str:
    """`value` as a TOML basic string."""
    escaped = value.replace("\\", "\\\\").replace('"', '\\"')
    if any(ord(ch) < 0x20 or ord(ch) == 0x7F for ch in escaped):
        raise ConfigError(f"{value!r}: control characters are not allowed")
    return f'"{escaped}"'


def _unit_path(path: Path) -> str:
    """A path for a unit file setting: `%` escaped (systemd's specifiers), no quoting there."""
    text = str(path)
    if any(ch.isspace() or ch in "\"'\\" for ch in text):
        raise ConfigError(f"{text}: a systemd unit cannot name a folder with spaces or quotes")
    return text.replace("%", "%%")


def _unit_word(word: str) -> str:
    """One word of ExecStart, quoted the way systemd reads it, `%` and `$` escaped."""
    escaped = word.replace("%", "%%").replace("$", "$$")
    if any(ch.isspace() or ch in "\"'\\;" for ch in escaped):
        return '"' + escaped.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return escaped


_TLS_KEYS = f"""\
# HTTPS for the pages, the API and Socket.IO: phones get the full player page (a secure
# context). `arena init --tls` made this pair for this machine's names and addresses; install
# {TLS_DIR}/{CA_FILE} on a phone once and its browser trusts it. Another pair: set both paths.
tls_cert = "{TLS_DIR}/{CERT_FILE}"
tls_key = "{TLS_DIR}/{KEY_FILE}"
"""
_TLS_COMMENT = """\
# Plain http: phones on the LAN get no cross-origin isolation, no WebCodecs ImageDecoder and
# no Gamepad API. For HTTPS run `arena init DIR --tls`, or point to a certificate and its key:
# tls_cert = "tls/cert.pem"
# tls_key = "tls/key.pem"
"""

_CONFIG = """\
# arena.toml, written by `arena init`. Every key, its default and its meaning:
# docs/configuration.md. Paths are relative to this file. This file holds the operator password
# and the robots' tokens: keep it private (mode 600).

[markers]
# The printed markers' dictionary (`arena calibrate markers --dictionary ...` prints them).
dictionary = "DICT_4X4_1000"

[world]
# The world frame: the centre of floor marker 10 (15 cm wide) is (0, 0); x and y on the floor.
frame = "origin_marker"
origin_marker = 10
origin_marker_size_m = 0.15

[server]
# 0.0.0.0: reachable from the phones on the LAN. Players open $scheme://<this machine>:$port/
host = "0.0.0.0"
port = $port
# Scores (an embedded PostgreSQL unless [database] url is set), logs of runs, the lock.
data_dir = "data"
log_level = "INFO"
$tls

[operator]
# The console's password (/operator); ARENA_OPERATOR_PASSWORD, when set, wins over it.
password = $password

# [database]
# url = "postgresql://arena:secret@db.example.lan/arena"  # an external PostgreSQL instead

[gateway]
# The robots' TCP gateway: a robot says hello on main_port and gets a port from the pool.
main_port = 18080
pool_ports = [18081, 18090]

[[cameras]]
# The overhead phone running IP Webcam, 1920x1080, about 2 m above the floor looking down.
# Until it answers, the console shows it as connecting or offline; nothing else waits for it.
name = "top"
source = $camera
# Calibrate it at the resolution and focus it runs at (arena calibrate capture, then run),
# then point to the result:
# calibration = "calibrations/top/1920x1080/calibration.yaml"

[[robots]]
# One table per robot: its marker (id, printed size, height of the marker above the floor),
# its wheels, and the token its client sends (the same in the EV3's robot.ini).
name = "robot1"
marker_id = 11
marker_size_m = 0.11
marker_height_m = 0.10
wheel_radius_m = 0.0275
wheel_distance_m = 0.114
token = $token1
# Its own phone camera for the game's first-person view (IP Webcam on the robot):
# camera = "http://192.168.1.61:8080/video"
# camera_calibration = "calibrations/robot1/640x480/calibration.yaml"
# camera_offset_m = { forward = 0.075, right = -0.05, up = -0.055 }

[[robots]]
name = "robot2"
marker_id = 12
marker_size_m = 0.11
marker_height_m = 0.10
wheel_radius_m = 0.0275
wheel_distance_m = 0.114
token = $token2

[game]
# The zombie game's playing field in world metres around the origin marker.
bounds_m = { x_min = -1.0, y_min = -0.75, x_max = 1.0, y_max = 0.75 }
difficulty = "normal"
# Virtual obstacles the zombies walk around and bullets stop at:
# [[game.obstacles]]
# type = "box"
# position = [0.5, 0.0]
# size = [0.2, 0.2]
"""

_UNIT = """\
# Written by `arena init --systemd`. Install: sudo cp arena.service /etc/systemd/system/ &&
# sudo systemctl daemon-reload && sudo systemctl enable --now arena.service
[Unit]
Description=Arena server ($folder)
Wants=network-online.target
After=network-online.target

[Service]
Type=exec
${user}WorkingDirectory=$folder
ExecStart=$exec_start
# SIGTERM to arena serve alone (KillMode=mixed): it stops the robots, its services and then
# its own PostgreSQL; whatever is left after TimeoutStopSec is killed.
KillSignal=SIGTERM
KillMode=mixed
TimeoutStopSec=30
Restart=on-failure
RestartSec=2
# A bad arena.toml (exit code 2) is not restarted: fix the key the log names.
RestartPreventExitStatus=$no_restart

[Install]
WantedBy=multi-user.target
"""
