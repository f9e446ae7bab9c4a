"""arena.toml -> frozen, validated dataclasses; every error names the file, the key path and why.

Each key is read by the kind its table declares (arena.config.types); what is checked here is
what ties keys together: unique names and ids, ports that must not clash, computed defaults.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from arena.config.calibration import CalibrationError, principal_point_problem, read_calibration
from arena.config.game import parse_game
from arena.config.schema import Context, read_table
from arena.config.tables import ConfigError, Section, fail
from arena.config.tls import TlsError, server_context
from arena.config.types import (
    TOP_LEVEL,
    ArenaConfig,
    CameraConfig,
    DatabaseConfig,
    GatewayConfig,
    HubConfig,
    LeagueConfig,
    MarkersConfig,
    MissionsConfig,
    OperatorConfig,
    RecordingConfig,
    RobotConfig,
    ServerConfig,
    TrackingConfig,
    WorldConfig,
)
from arena.model.dictionaries import dictionary_size

Overrides = Mapping[str, tuple[str, object]]
"""Values from outside the file by dotted key, labelled: {"server.port": ("--port", 8081)}."""


def load_config(path: str | Path, overrides: Overrides | None = None) -> ArenaConfig:
    """Read and validate an arena.toml file; raise ConfigError with one clear line.

    `overrides` (arena.config.layers: flags, then environment variables) win over the file.
    """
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
    return parse_config(data, path, overrides)


def parse_config(
    data: dict[str, Any], path: Path, overrides: Overrides | None = None
) -> ArenaConfig:
    """Validate an already parsed TOML document that came from `path`."""
    root = Section(data, path.name, "", path.parent)
    root.only(*TOP_LEVEL)
    layered = _by_table(overrides or {})

    def table(name: str) -> Section:
        return root.section(name).overlay(layered.get(name, {}))

    markers = read_table(MarkersConfig, table("markers"), Context())
    ctx = Context(id_count=dictionary_size(markers.dictionary))
    world = _world(table("world"), ctx)
    cameras = _cameras(root, ctx)
    robots = _robots(root, world, ctx)
    if world.frame == "camera":
        _camera_frame_needs(table("world"), cameras, robots)
    gateway = _gateway(table("gateway"), ctx)
    server_sec = table("server")
    server = read_table(ServerConfig, server_sec, ctx)
    _check_tls(server_sec, server)
    clash = port_clash(server.port, gateway)
    if clash:
        fail(server_sec.key("port"), clash)
    game_sec = table("game")
    game = parse_game(game_sec, "game" in root.data, world, ctx)
    if game is None and layered.get("game"):
        label = next(iter(layered["game"].values()))[0]
        fail(label, "there is no game: no [game] table and no corner_markers world")
    return ArenaConfig(
        path=path,
        dictionary=markers.dictionary,
        server=server,
        database=read_table(DatabaseConfig, table("database"), ctx),
        world=world,
        cameras=cameras,
        robots=robots,
        gateway=gateway,
        tracking=read_table(TrackingConfig, table("tracking"), ctx),
        missions=_missions(table("missions"), world, ctx),
        game=game,
        operator=read_table(OperatorConfig, table("operator"), ctx),
        recording=_recording(table("recording"), ctx),
        hub=read_table(HubConfig, table("hub"), ctx),
        league=read_table(LeagueConfig, table("league"), ctx),
    )


def _recording(sec: Section, ctx: Context) -> RecordingConfig | None:
    """The [recording] table; None when it has no `dir`: nothing is recorded."""
    if "dir" not in sec.data:
        if sec.data:
            fail(sec.key("dir"), "is required to record (the folder for the MCAP files)")
        return None
    recording = read_table(RecordingConfig, sec, ctx)
    if recording.max_total_mb < recording.max_file_mb:
        fail(
            sec.key("max_total_mb"),
            f"{recording.max_total_mb:g} is less than max_file_mb {recording.max_file_mb:g}",
        )
    return recording


def _check_tls(sec: Section, server: ServerConfig) -> None:
    """Both of tls_cert and tls_key or neither, and a pair a TLS server can load."""
    cert, key = server.tls_cert, server.tls_key
    if (cert is None) != (key is None):
        missing = "tls_key" if key is None else "tls_cert"
        fail(sec.key(missing), "is needed too: HTTPS takes both tls_cert and tls_key")
    if cert is not None and key is not None:
        try:
            server_context(cert, key)
        except TlsError as err:
            fail(sec.key("tls_cert" if err.which == "certificate" else "tls_key"), str(err))


def _by_table(overrides: Overrides) -> dict[str, dict[str, tuple[str, object]]]:
    """{"server.port": v} -> {"server": {"port": v}}."""
    tables: dict[str, dict[str, tuple[str, object]]] = {}
    for dotted, value in overrides.items():
        table, _, key = dotted.partition(".")
        tables.setdefault(table, {})[key] = value
    return tables


def _missions(sec: Section, world: WorldConfig, ctx: Context) -> MissionsConfig:
    """The [missions] section; the area defaults to the corner-marker rectangle when there is one."""
    area = None
    if world.width_m is not None and world.height_m is not None:
        area = (0.0, 0.0, world.width_m, world.height_m)
    missions = read_table(MissionsConfig, sec, ctx, defaults={"area_m": area})
    area, paper = missions.area_m, missions.paper_m
    if paper is not None and area is not None:
        inside = area[0] <= paper[0] and area[1] <= paper[1]
        if not (inside and paper[2] <= area[2] and paper[3] <= area[3]):
            fail(sec.key("paper_m"), f"{list(paper)} is not inside the area {list(area)}")
    return missions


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


def _world(sec: Section, ctx: Context) -> WorldConfig:
    """The [world] table: a frame set by one origin marker or four corner markers."""
    world = read_table(WorldConfig, sec, ctx)
    if world.frame == "camera":
        # The camera's own frame: no floor marker; the robots' markers give the floor.
        for key in sec.data:
            if key != "frame":
                fail(sec.key(key), 'is not used with world.frame = "camera"')
        return world
    if world.frame == "origin_marker":
        return _map_markers(sec, world)
    for name in ("corner_markers", "corner_marker_size_m", "width_m", "height_m"):
        if getattr(world, name) is None:
            fail(sec.key(name), "is required")
    assert world.corner_markers is not None and world.corner_marker_size_m is not None
    corners = sec.section("corner_markers")
    seen: dict[int, str] = {}
    for key, marker_id in zip(
        ("bottom_left", "bottom_right", "top_left", "top_right"),
        world.corner_markers.ids(),
        strict=True,
    ):
        if marker_id in seen:
            fail(corners.key(key), f"{marker_id} is already used by {seen[marker_id]}")
        seen[marker_id] = corners.key(key)
    world = dataclasses.replace(
        world,
        origin_marker=world.corner_markers.bottom_left,
        origin_marker_size_m=world.corner_marker_size_m,
    )
    return _map_markers(sec, world)


def _map_markers(sec: Section, world: WorldConfig) -> WorldConfig:
    """The map markers are none of the frame's; their size defaults to the frame markers'."""
    frame = set(world.floor_marker_ids())
    for marker_id in world.map_markers:
        if marker_id in frame:
            fail(sec.key("map_markers"), f"{marker_id} is already a marker of the world frame")
    if world.map_marker_size_m is None:
        world = dataclasses.replace(world, map_marker_size_m=world.origin_marker_size_m)
    return world


def _camera_frame_needs(
    sec: Section, cameras: tuple[CameraConfig, ...], robots: tuple[RobotConfig, ...]
) -> None:
    """The `camera` frame is one camera's, and its floor comes from the robots' markers."""
    if len(cameras) > 1:
        fail(
            sec.key("frame"),
            f'"camera" is the frame of one camera, and {len(cameras)} are configured',
        )
    if not robots:
        fail(
            sec.key("frame"),
            '"camera" finds the floor from the robots\' markers: configure [[robots]]',
        )


def _cameras(root: Section, ctx: Context) -> tuple[CameraConfig, ...]:
    """The [[cameras]] tables, rejecting duplicate names and unusable calibration files."""
    cameras: list[CameraConfig] = []
    names: dict[str, str] = {}
    for cam in root.table_list("cameras"):
        camera = read_table(CameraConfig, cam, ctx)
        if camera.name in names:
            fail(cam.key("name"), f"{camera.name!r} is already used by {names[camera.name]}")
        names[camera.name] = cam.where
        if camera.calibration is not None:
            size = None
            if camera.width is not None and camera.height is not None:
                size = (camera.width, camera.height)
            check_calibration_file(cam.key("calibration"), camera.calibration, size)
        cameras.append(camera)
    return tuple(cameras)


def _robots(root: Section, world: WorldConfig, ctx: Context) -> tuple[RobotConfig, ...]:
    """The [[robots]] tables, rejecting duplicate names, marker ids and agent ids."""
    robots: list[RobotConfig] = []
    names: dict[str, str] = {}
    ids: dict[int, str] = {m: f"the world floor marker {m}" for m in world.floor_marker_ids()}
    ids.update({m: f"the map marker {m} (world.map_markers)" for m in world.map_markers})
    agents: dict[int, str] = {}
    draw_tokens: dict[str, str] = {}
    for index, rob in enumerate(root.table_list("robots")):
        robot = read_table(RobotConfig, rob, ctx, defaults={"agent_id": index + 1})
        if robot.name in names:
            fail(rob.key("name"), f"{robot.name!r} is already used by {names[robot.name]}")
        names[robot.name] = rob.where
        if robot.marker_id in ids:
            fail(
                rob.key("marker_id"), f"{robot.marker_id} is already used by {ids[robot.marker_id]}"
            )
        ids[robot.marker_id] = f"{rob.where} ({robot.name})"
        if robot.agent_id in agents:
            fail(
                rob.key("agent_id"), f"{robot.agent_id} is already used by {agents[robot.agent_id]}"
            )
        agents[robot.agent_id] = f"{rob.where} ({robot.name})"
        if robot.draw_token is not None:
            if robot.draw_token in draw_tokens:
                other = draw_tokens[robot.draw_token]
                fail(rob.key("draw_token"), f"is the same as {other}'s (each robot needs its own)")
            draw_tokens[robot.draw_token] = rob.where
        if robot.camera_calibration is not None:
            check_calibration_file(rob.key("camera_calibration"), robot.camera_calibration)
        robots.append(robot)
    return tuple(robots)


def _gateway(sec: Section, ctx: Context) -> GatewayConfig:
    """The [gateway] table; the pool port range must not contain the main port."""
    gateway = read_table(GatewayConfig, sec, ctx)
    first, last = gateway.pool_ports
    if first <= gateway.main_port <= last:
        fail(sec.key("pool_ports"), f"{first}-{last} overlaps main_port {gateway.main_port}")
    if gateway.link_timeout_s <= gateway.heartbeat_s:
        # A link must survive at least one missed heartbeat before it counts as dead.
        fail(
            sec.key("link_timeout_s"),
            f"{gateway.link_timeout_s:g} must exceed heartbeat_s {gateway.heartbeat_s:g}",
        )
    return gateway
