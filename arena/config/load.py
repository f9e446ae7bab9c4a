"""arena.toml -> frozen, validated dataclasses; every error names the file, the key path and why."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from arena.config.calibration import CalibrationError, principal_point_problem, read_calibration
from arena.config.game import parse_game
from arena.config.recording import parse_recording
from arena.config.tables import ConfigError, Section, fail
from arena.config.tls import TlsError, server_context
from arena.config.types import (
    UDP_FORMATS,
    ArenaConfig,
    CameraConfig,
    CameraOffset,
    CornerMarkers,
    DatabaseConfig,
    GatewayConfig,
    MissionsConfig,
    OperatorConfig,
    RobotConfig,
    ServerConfig,
    TrackingConfig,
    WorldConfig,
)
from arena.model.dictionaries import dictionary_problem, dictionary_size

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")


def load_config(path: str | Path) -> ArenaConfig:
    """Read and validate an arena.toml file; raise ConfigError with one clear line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{path}: cannot read: {err}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from None
    return parse_config(data, path)


def parse_config(data: dict[str, Any], path: Path) -> ArenaConfig:
    """Validate an already parsed TOML document that came from `path`."""
    root = Section(data, path.name, "", path.parent)
    root.only(
        "markers",
        "world",
        "cameras",
        "robots",
        "server",
        "database",
        "gateway",
        "tracking",
        "missions",
        "game",
        "operator",
        "recording",
    )
    markers = root.section("markers")
    markers.only("dictionary")
    dictionary = markers.string("dictionary", "DICT_4X4_1000", min_len=1, max_len=64)
    problem = dictionary_problem(dictionary)
    if problem is not None:
        fail(markers.key("dictionary"), problem)
    id_count = dictionary_size(dictionary)

    world = _world(root.section("world"), id_count)
    cameras = _cameras(root)
    robots = _robots(root, world, id_count)
    gateway = _gateway(root.section("gateway"))
    server = _server(root.section("server"))
    clash = port_clash(server.port, gateway)
    if clash:
        fail(root.section("server").key("port"), clash)
    db = root.section("database")
    db.only("url")
    tracking = root.section("tracking")
    tracking.only("stale_after_s", "gate_sigma")
    missions = root.section("missions")
    missions.only(
        "segment_size",
        "dt_s",
        "area_m",
        "paper_m",
        "speed_m_s",
        "control_hz",
        "safety_distance_m",
        "command_latency_s",
        "lost_after_s",
    )
    operator = root.section("operator")
    operator.only("password")
    return ArenaConfig(
        path=path,
        dictionary=dictionary,
        server=server,
        database=DatabaseConfig(url=db.string("url", None)),
        world=world,
        cameras=cameras,
        robots=robots,
        gateway=gateway,
        tracking=TrackingConfig(
            stale_after_s=tracking.positive("stale_after_s", 1.0),
            gate_sigma=tracking.positive("gate_sigma", 4.0),
        ),
        missions=_missions(missions, world),
        game=parse_game(root, world),
        recording=parse_recording(root.section("recording")),
        operator=OperatorConfig(password=operator.string("password", None, min_len=8)),
    )


def _missions(sec: Section, world: WorldConfig) -> MissionsConfig:
    """The [missions] section; the area defaults to the corner-marker rectangle when there is one."""
    area = sec.rectangle("area_m")
    if area is None and world.width_m is not None and world.height_m is not None:
        area = (0.0, 0.0, world.width_m, world.height_m)
    paper = sec.rectangle("paper_m")
    if paper is not None and area is not None:
        inside = area[0] <= paper[0] and area[1] <= paper[1]
        if not (inside and paper[2] <= area[2] and paper[3] <= area[3]):
            fail(sec.key("paper_m"), f"{list(paper)} is not inside the area {list(area)}")
    command_latency = sec.number("command_latency_s", 0.05, low=0.0)
    if command_latency > 1.0:
        fail(sec.key("command_latency_s"), f"{command_latency:g} s is more than 1 s")
    control_hz = sec.positive("control_hz", 20.0)
    if not 2.0 <= control_hz <= 100.0:
        fail(sec.key("control_hz"), f"{control_hz:g} is outside 2..100")
    return MissionsConfig(
        segment_size=sec.integer("segment_size", 8, low=1, high=256),
        dt_s=sec.positive("dt_s", 0.5),
        area_m=area,
        paper_m=paper,
        speed_m_s=sec.positive("speed_m_s", 0.15),
        control_hz=control_hz,
        safety_distance_m=sec.positive("safety_distance_m", 0.2),
        command_latency_s=command_latency,
        lost_after_s=sec.positive("lost_after_s", 0.3),
    )


def port_clash(http_port: int, gateway: GatewayConfig) -> str | None:
    """Why the HTTP port cannot be used beside the robot gateway's ports, or None."""
    if http_port == gateway.main_port:
        return f"{http_port} is also gateway.main_port"
    if gateway.pool_first <= http_port <= gateway.pool_last:
        return f"{http_port} is inside gateway.pool_ports {gateway.pool_first}-{gateway.pool_last}"
    return None


def check_calibration_file(
    where: str, path: Path, frame_size: tuple[int, int] | None = None
) -> None:
    """Fail with the key path `where` unless `path` is a calibration file the cameras can use
    (for frames of `frame_size` when the camera's size is configured)."""
    try:
        calibration = read_calibration(path)
    except CalibrationError as err:
        fail(where, str(err))
    if frame_size is None:
        return
    width, height = frame_size
    if calibration.size is None:
        problem = principal_point_problem(calibration.matrix, width, height)
        if problem is not None:
            fail(where, f"calibration file {path} stores no image size and {problem}")
    elif abs(calibration.size[0] * height / (calibration.size[1] * width) - 1) > 0.01:
        stored = f"{calibration.size[0]}x{calibration.size[1]}"
        fail(where, f"calibration file {path} is for {stored} images, not {width}x{height}")


def _server(sec: Section) -> ServerConfig:
    """Parse the [server] table: listen address, data folder and log level."""
    sec.only(
        "host",
        "port",
        "data_dir",
        "log_level",
        "allowed_hosts",
        "max_connections_per_address",
        "tls_cert",
        "tls_key",
    )
    hosts = sec.data.get("allowed_hosts", [])
    if not isinstance(hosts, list) or not all(
        isinstance(h, str) and 0 < len(h) <= 253 and h.strip() == h for h in hosts
    ):
        fail(sec.key("allowed_hosts"), 'must be a list of host names, like ["arena.local"]')
    cert, key = sec.path("tls_cert", None), sec.path("tls_key", None)
    if (cert is None) != (key is None):
        missing = "tls_key" if key is None else "tls_cert"
        fail(sec.key(missing), "is needed too: HTTPS takes both tls_cert and tls_key")
    if cert is not None and key is not None:
        try:
            server_context(cert, key)
        except TlsError as err:
            fail(sec.key("tls_cert" if err.which == "certificate" else "tls_key"), str(err))
    return ServerConfig(
        host=sec.string("host", "127.0.0.1"),
        port=sec.integer("port", 8080, low=1, high=65535),
        data_dir=sec.path("data_dir", Path(".arena")),
        log_level=sec.choice("log_level", LOG_LEVELS, "INFO"),
        allowed_hosts=tuple(h.lower() for h in hosts),
        max_connections_per_address=sec.integer(
            "max_connections_per_address", 64, low=1, high=100_000
        ),
        tls_cert=cert,
        tls_key=key,
    )


def _world(sec: Section, id_count: int) -> WorldConfig:
    """Parse the [world] table into a frame set by one origin marker or four corner markers."""
    sec.only(
        "frame",
        "origin_marker",
        "origin_marker_size_m",
        "corner_markers",
        "corner_marker_size_m",
        "width_m",
        "height_m",
    )
    frame = sec.choice("frame", ("origin_marker", "corner_markers"), "origin_marker")
    if frame == "origin_marker":
        origin = sec.integer("origin_marker", 10, low=0, high=id_count - 1)
        return WorldConfig(
            frame=frame,
            origin_marker=origin,
            origin_marker_size_m=sec.positive("origin_marker_size_m", 0.15),
        )
    corners_sec = sec.section("corner_markers", required=True)
    corners_sec.only("bottom_left", "bottom_right", "top_left", "top_right")
    ids = {
        k: corners_sec.integer(k, low=0, high=id_count - 1)
        for k in ("bottom_left", "bottom_right", "top_left", "top_right")
    }
    seen: dict[int, str] = {}
    for key, marker_id in ids.items():
        if marker_id in seen:
            fail(corners_sec.key(key), f"{marker_id} is already used by {seen[marker_id]}")
        seen[marker_id] = corners_sec.key(key)
    size = sec.positive("corner_marker_size_m")
    return WorldConfig(
        frame=frame,
        origin_marker=ids["bottom_left"],
        origin_marker_size_m=size,
        corner_markers=CornerMarkers(**ids),
        corner_marker_size_m=size,
        width_m=sec.positive("width_m"),
        height_m=sec.positive("height_m"),
    )


def _cameras(root: Section) -> tuple[CameraConfig, ...]:
    """Parse the [[cameras]] tables, rejecting duplicate names and missing calibration files."""
    cameras: list[CameraConfig] = []
    names: dict[str, str] = {}
    for cam in root.table_list("cameras"):
        cam.only("name", "source", "calibration", "width", "height", "fps", "focus", "mode", "loop")
        name = cam.string("name", min_len=1, max_len=64)
        if name in names:
            fail(cam.key("name"), f"{name!r} is already used by {names[name]}")
        names[name] = cam.where
        calibration = cam.path("calibration", None)
        width = cam.integer("width", None, low=1, high=16384)
        height = cam.integer("height", None, low=1, high=16384)
        if calibration is not None:
            size = (width, height) if width is not None and height is not None else None
            check_calibration_file(cam.key("calibration"), calibration, size)
        cameras.append(
            CameraConfig(
                name=name,
                source=cam.string("source", min_len=1),
                calibration=calibration,
                width=width,
                height=height,
                fps=cam.positive("fps", None),
                focus=cam.number("focus", None),
                mode=cam.choice("mode", ("mjpeg", "shot"), "mjpeg"),
                loop=cam.boolean("loop", False),
            )
        )
    return tuple(cameras)


def _robots(root: Section, world: WorldConfig, id_count: int) -> tuple[RobotConfig, ...]:
    """Parse the [[robots]] tables, rejecting duplicate names, marker ids and agent ids."""
    robots: list[RobotConfig] = []
    names: dict[str, str] = {}
    floor = {m: f"world floor marker {m}" for m in world.floor_marker_ids()}
    ids: dict[int, str] = {}
    agents: dict[int, str] = {}
    draw_tokens: dict[str, str] = {}
    for index, rob in enumerate(root.table_list("robots")):
        rob.only(
            "name",
            "marker_id",
            "marker_size_m",
            "marker_height_m",
            "wheel_radius_m",
            "wheel_distance_m",
            "camera",
            "camera_calibration",
            "camera_offset_m",
            "camera_pitch_rad",
            "camera_latency_s",
            "agent_id",
            "udp_pose",
            "udp_format",
            "token",
            "agent_token",
            "draw_token",
            "max_wheel_speed_rad_s",
        )
        name = rob.string("name", min_len=1, max_len=64)
        if name in names:
            fail(rob.key("name"), f"{name!r} is already used by {names[name]}")
        names[name] = rob.where
        marker_id = rob.integer("marker_id", low=0, high=id_count - 1)
        if marker_id in floor:
            fail(rob.key("marker_id"), f"{marker_id} is already used by the {floor[marker_id]}")
        if marker_id in ids:
            fail(rob.key("marker_id"), f"{marker_id} is already used by {ids[marker_id]}")
        ids[marker_id] = f"{rob.where} ({name})"
        agent_id = rob.integer("agent_id", index + 1, low=1, high=10_000)
        if agent_id in agents:
            fail(rob.key("agent_id"), f"{agent_id} is already used by {agents[agent_id]}")
        agents[agent_id] = f"{rob.where} ({name})"
        calibration = rob.path("camera_calibration", None)
        if calibration is not None:
            check_calibration_file(rob.key("camera_calibration"), calibration)
        offset = rob.section("camera_offset_m")
        offset.only("forward", "right", "up")
        pitch = rob.number("camera_pitch_rad", 0.0)
        if abs(pitch) >= 1.5:
            fail(
                rob.key("camera_pitch_rad"),
                f"{pitch:g} rad: the camera must look ahead (|pitch| < 1.5)",
            )
        latency = rob.number("camera_latency_s", 0.1, low=0.0)
        if latency > 5.0:
            fail(
                rob.key("camera_latency_s"), f"{latency:g} s is not a camera latency (at most 5 s)"
            )
        robots.append(
            RobotConfig(
                name=name,
                marker_id=marker_id,
                marker_size_m=rob.positive("marker_size_m"),
                marker_height_m=rob.number("marker_height_m", 0.0, low=0.0),
                wheel_radius_m=rob.positive("wheel_radius_m"),
                wheel_distance_m=rob.positive("wheel_distance_m"),
                agent_id=agent_id,
                camera=rob.string("camera", None, min_len=1),
                camera_calibration=calibration,
                camera_offset_m=CameraOffset(
                    forward=offset.number("forward", 0.0),
                    right=offset.number("right", 0.0),
                    up=offset.number("up", 0.0),
                ),
                camera_pitch_rad=pitch,
                camera_latency_s=latency,
                udp_pose=rob.host_port("udp_pose", None),
                udp_format=rob.choice("udp_format", UDP_FORMATS, "json"),
                token=rob.string("token", None, min_len=1),
                agent_token=rob.string("agent_token", None, min_len=1),
                draw_token=_draw_token(rob, draw_tokens),
                max_wheel_speed_rad_s=rob.positive("max_wheel_speed_rad_s", 20.0),
            )
        )
    return tuple(robots)


def _draw_token(rob: Section, seen: dict[str, str]) -> str | None:
    """A robot's drawing token: long enough not to be guessed, and no other robot's."""
    token = rob.string("draw_token", None, min_len=16, max_len=256)
    if token is None:
        return None
    if token in seen:
        fail(rob.key("draw_token"), f"is the same as {seen[token]}'s (each robot needs its own)")
    if not token.isascii() or not token.isprintable() or " " in token:
        fail(rob.key("draw_token"), "must be printable ASCII without spaces (it goes in a URL)")
    seen[token] = rob.where
    return token


def _gateway(sec: Section) -> GatewayConfig:
    """Parse the [gateway] table; the pool port range must not contain the main port."""
    sec.only(
        "host",
        "main_port",
        "pool_ports",
        "handshake_timeout_s",
        "heartbeat_s",
        "link_timeout_s",
        "drive_hz",
    )
    main_port = sec.integer("main_port", 18080, low=1024, high=65535)
    first, last = sec.port_range("pool_ports", (18081, 18090))
    if first <= main_port <= last:
        fail(sec.key("pool_ports"), f"{first}-{last} overlaps main_port {main_port}")
    heartbeat_s = sec.positive("heartbeat_s", 0.5)
    link_timeout_s = sec.positive("link_timeout_s", 1.5)
    if link_timeout_s <= heartbeat_s:
        # A link must survive at least one missed heartbeat before it counts as dead.
        fail(
            sec.key("link_timeout_s"), f"{link_timeout_s:g} must exceed heartbeat_s {heartbeat_s:g}"
        )
    return GatewayConfig(
        host=sec.string("host", "0.0.0.0"),
        main_port=main_port,
        pool_first=first,
        pool_last=last,
        handshake_timeout_s=sec.positive("handshake_timeout_s", 3.0),
        heartbeat_s=heartbeat_s,
        link_timeout_s=link_timeout_s,
        drive_hz=sec.positive("drive_hz", 30.0),
    )
