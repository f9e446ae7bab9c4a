"""The arena.toml schema: each table a frozen dataclass, each key declared once with its kind
(type and bounds), default and doc string. The loader, the environment variables and the
configuration reference (docs/configuration.md) are all made from these declarations."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from arena.config.schema import (
    Choice,
    Extent,
    FilePath,
    Flag,
    HostNames,
    HostPort,
    Integer,
    Kind,
    MarkerId,
    MarkerIds,
    Number,
    Point,
    PortRange,
    Rectangle,
    Size,
    Table,
    TableList,
    Text,
    config_table,
    required,
    setting,
)
from arena.model.dictionaries import dictionary_problem
from arena.model.fpv import CameraMount

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
MIB = 1024 * 1024
DIFFICULTIES = ("easy", "normal", "hard")
UDP_FORMATS = ("json", "seed002")  # a robot's `udp_format`


def url_token_problem(token: str) -> str | None:
    """Why `token` cannot be a secret in a URL, or None."""
    if not token.isascii() or not token.isprintable() or " " in token:
        return "must be printable ASCII without spaces (it goes in a URL)"
    return None


@config_table
class MarkersConfig:
    """The ArUco dictionary every marker of the arena is printed from."""

    dictionary: str = setting(
        Text(
            1,
            64,
            check=dictionary_problem,
            shown="an OpenCV predefined name (`DICT_4X4_50` … `DICT_APRILTAG_36h11`),"
            " `DICT_<D>X<D>_<N>` (D 3..8, N 1..1000) or `ARENA_3X3_32`",
        ),
        default="DICT_4X4_1000",
        doc="the marker dictionary (see [Marker dictionaries](#marker-dictionaries)); a"
        " `DICT_<D>X<D>_<N>` that OpenCV does not predefine is `cv2.aruco.extendDictionary(N, D)`"
        " with OpenCV's default seed, as the zombie game's marker generator made its markers"
        " (`DICT_3X3_32`)",
    )


@config_table
class ServerConfig:
    """Where `arena serve` listens and keeps its data."""

    host: str = setting(Text(min_len=1), default="127.0.0.1", doc="the HTTP listen address")
    port: int = setting(
        Integer(1, 65535),
        default=8080,
        doc="the HTTP port; not `gateway.main_port` nor inside `gateway.pool_ports`",
    )
    data_dir: Path = setting(
        FilePath(),
        default=Path(".arena"),
        env="ARENA_DATA_DIR",
        doc="the data folder: the embedded PostgreSQL cluster, the lock, uploads",
    )
    log_level: str = setting(Choice(LOG_LEVELS), default="INFO", doc="the log level")
    # Host names the server answers to besides its own addresses and localhost (DNS rebinding).
    allowed_hosts: tuple[str, ...] = setting(
        HostNames(),
        default=(),
        doc="host names the server answers to besides its own addresses and localhost, like"
        ' Django\'s `ALLOWED_HOSTS` (`"arena.local"`, `".lan"`, `"*"`)',
    )
    max_connections_per_address: int = setting(
        Integer(1, 100_000),
        default=64,
        doc="open HTTP connections one client address may hold",
    )
    tls_cert: Path | None = setting(
        FilePath(),
        default=None,
        doc="HTTPS: a PEM certificate (its chain after it); with `tls_key` the same port serves"
        " the pages, the API and Socket.IO over TLS",
    )
    tls_key: Path | None = setting(
        FilePath(), default=None, doc="the certificate's unencrypted PEM key (mode 0600)"
    )

    @property
    def scheme(self) -> str:
        """How browsers reach the server: "https" with a certificate, else "http"."""
        return "https" if self.tls_cert is not None else "http"


@config_table
class OperatorConfig:
    """The operator console's password."""

    password: str | None = setting(
        Text(min_len=8),
        default=None,
        secret=True,
        doc="the operator's password; without one the operator console stays closed",
    )


@config_table
class DatabaseConfig:
    """PostgreSQL, an explicit URL or the embedded private cluster."""

    url: str | None = setting(
        Text(min_len=1),
        default=None,
        secret=True,
        default_doc="the embedded cluster in `server.data_dir`",
        doc="a PostgreSQL URL (`postgresql://user:password@host/db`) instead of the embedded cluster",
    )


@config_table
class CornerMarkers:
    """Ids of the four floor markers of a `corner_markers` world frame."""

    bottom_left: int = required(MarkerId(), doc="the marker whose outer corner is (0, 0)")
    bottom_right: int = required(MarkerId(), doc="the marker at (width_m, 0)")
    top_left: int = required(MarkerId(), doc="the marker at (0, height_m)")
    top_right: int = required(MarkerId(), doc="the marker at (width_m, height_m)")

    def ids(self) -> tuple[int, int, int, int]:
        """The four ids in the order bottom-left, bottom-right, top-left, top-right."""
        return (self.bottom_left, self.bottom_right, self.top_left, self.top_right)


@config_table
class WorldConfig:
    """How the world frame is defined: by one origin marker, four corner markers, or the one
    camera itself."""

    frame: str = setting(
        Choice(("origin_marker", "corner_markers", "camera")),
        default="origin_marker",
        doc="`origin_marker`: one floor marker is (0, 0); `corner_markers`: four mark a rectangle;"
        " `camera`: no floor marker, the one camera's own frame (see [The camera frame]"
        "(#the-camera-frame)); it takes no other `[world]` key",
    )
    origin_marker: int = setting(
        MarkerId(),
        default=10,
        default_doc="10; `corner_markers.bottom_left` with `corner_markers`",
        doc="the floor marker whose centre is (0, 0)",
    )
    origin_marker_size_m: float = setting(
        Number(positive=True),
        default=0.15,
        default_doc="0.15; `corner_marker_size_m` with `corner_markers`",
        doc="its printed side, metres",
    )
    corner_markers: CornerMarkers | None = setting(
        Table(CornerMarkers),
        default=None,
        doc="the four corner markers' ids; their outer corners span (0, 0)-(width_m, height_m);"
        " required with `corner_markers`",
    )
    corner_marker_size_m: float | None = setting(
        Number(positive=True),
        default=None,
        doc="their printed side, metres; required with `corner_markers`",
    )
    width_m: float | None = setting(
        Number(positive=True),
        default=None,
        doc="the rectangle's width (x), metres; required with `corner_markers`",
    )
    height_m: float | None = setting(
        Number(positive=True),
        default=None,
        doc="the rectangle's height (y), metres; required with `corner_markers`",
    )

    map_markers: tuple[int, ...] = setting(
        MarkerIds(),
        default=(),
        doc="more floor markers, lying where nobody measured: the cameras' views map them (see"
        " [The floor-marker map](#the-floor-marker-map)) and every camera is placed in the world"
        " through all the mapped and frame markers it sees; not with `camera`",
    )
    map_marker_size_m: float | None = setting(
        Number(positive=True),
        default=None,
        default_doc="`origin_marker_size_m` (`corner_marker_size_m` with `corner_markers`)",
        doc="the map markers' printed side, metres",
    )

    def floor_marker_ids(self) -> tuple[int, ...]:
        """Ids of the markers lying on the floor that define the frame."""
        if self.frame == "corner_markers" and self.corner_markers is not None:
            return self.corner_markers.ids()
        if self.frame == "camera":
            return ()
        return (self.origin_marker,)

    def all_floor_marker_ids(self) -> tuple[int, ...]:
        """The frame's floor markers, then the map's."""
        return self.floor_marker_ids() + self.map_markers


@config_table
class CameraConfig:
    """One overhead camera."""

    name: str = required(Text(1, 64), doc="the camera's name, unique")
    source: str = required(
        Text(min_len=1),
        doc='IP Webcam MJPEG URL (`http://phone:8080/video`), device index `"0"`, video file or'
        " image folder",
    )
    calibration: Path | None = setting(
        FilePath(),
        default=None,
        doc="a calibration file as any of the systems made it (see [Calibration"
        " files](#calibration-files)), checked at load; without it the camera is not read and"
        " reports `not calibrated`",
    )
    width: int | None = setting(Integer(1, 16384), default=None, doc="device capture width, pixels")
    height: int | None = setting(
        Integer(1, 16384), default=None, doc="device capture height, pixels"
    )
    fps: float | None = setting(Number(positive=True), default=None, doc="device capture rate")
    focus: float | None = setting(
        Number(), default=None, doc="pins a device's lens focus (autofocus is always off)"
    )
    mode: str = setting(
        Choice(("mjpeg", "shot")),
        default="mjpeg",
        doc="`shot` polls IP Webcam's `/shot.jpg` instead of reading its MJPEG stream",
    )
    loop: bool = setting(
        Flag(), default=False, doc="replay a video file or image folder from the start (demos)"
    )
    latency_s: float = setting(
        Number(0.0, 0.5, above="s is not a live camera's latency (at most 0.5 s)"),
        default=0.0,
        doc="how long after capture a live camera's frames arrive when it does not stamp them"
        " (IP Webcam sends no `X-Timestamp`): a frame's capture time is its arrival minus this;"
        " measure yours ([Times along the AR chain](architecture.md#times-along-the-ar-chain))",
    )


@config_table
class CameraOffset:
    """Where a robot's own camera sits relative to its marker centre (metres)."""

    forward: float = setting(Number(), default=0.0, doc="ahead of the marker centre")
    right: float = setting(Number(), default=0.0, doc="to the right of it")
    up: float = setting(
        Number(), default=0.0, doc="above the marker (the camera is `marker_height_m + up` high)"
    )


@config_table
class RobotConfig:
    """One robot, its marker, geometry, optional camera and links."""

    name: str = required(Text(1, 64), doc="the robot's name, unique (its `robot.ini` says it too)")
    marker_id: int = required(
        MarkerId(), doc="the id of the marker on top; unique across robots and floor markers"
    )
    marker_size_m: float = required(Number(positive=True), doc="the printed marker's side, metres")
    marker_height_m: float = setting(
        Number(low=0.0), default=0.0, doc="the marker's height above the floor, metres"
    )
    wheel_radius_m: float = required(Number(positive=True), doc="wheel radius, metres")
    wheel_distance_m: float = required(
        Number(positive=True), doc="distance between the wheels, metres"
    )
    agent_id: int = required(
        Integer(1, 10_000),
        default_doc="its 1-based place in `[[robots]]`",
        doc="its id on the microcontroller HTTP API; unique",
    )
    camera: str | None = setting(
        Text(min_len=1), default=None, doc="the robot's own front camera (an IP Webcam URL)"
    )
    camera_calibration: Path | None = setting(
        FilePath(), default=None, doc="that camera's calibration file (as `cameras.calibration`)"
    )
    camera_offset_m: CameraOffset = setting(
        Table(CameraOffset),
        default_factory=CameraOffset,
        doc="where the robot's camera sits: `{ forward, right, up }` metres from the marker centre",
    )
    camera_pitch_rad: float = setting(
        Number(
            -1.5, 1.5, open_range=True, reason="rad: the camera must look ahead (|pitch| < 1.5)"
        ),
        default=0.0,
        doc="the robot camera's tilt about its image x axis, positive nose up",
    )
    camera_latency_s: float = setting(
        Number(0.0, 5.0, above="s is not a camera latency (at most 5 s)"),
        default=0.1,
        doc="how long after capture its frames arrive: a frame's overlay pose is the tracked pose"
        " then; a guess for a phone on Wi-Fi, measure yours",
    )
    udp_pose: tuple[str, int] | None = setting(
        HostPort(), default=None, doc="where to send a JSON datagram per new pose"
    )
    udp_format: str = setting(
        Choice(UDP_FORMATS),
        default="json",
        doc="the datagrams' format: `seed002` is the text list seed 002's robot parses",
    )
    token: str | None = setting(
        Text(min_len=1),
        default=None,
        secret=True,
        doc="shared secret of the robot's TCP handshake (the same in its `robot.ini`); set one"
        " for every robot",
    )
    agent_token: str | None = setting(
        Text(min_len=1),
        default=None,
        secret=True,
        doc="secret the robot sends on the microcontroller API's `PUT` routes (`X-Agent-Token`)",
    )
    draw_token: str | None = setting(
        Text(16, 256, check=url_token_problem),
        default=None,
        secret=True,
        doc="secret of the robot's own drawing link `/draw#token=…` (printable ASCII without"
        " spaces, each robot its own): draws, starts and quits that robot alone without the"
        " operator password",
    )
    max_wheel_speed_rad_s: float = setting(
        Number(positive=True), default=20.0, doc="wheel speed clamp, rad/s"
    )

    def camera_mount(self) -> CameraMount:
        """The robot camera's mount in arena.model.fpv's convention (`up` counts from the marker)."""
        o = self.camera_offset_m
        return CameraMount.on_robot(
            o.forward, o.right, o.up, self.marker_height_m, self.camera_pitch_rad
        )


@config_table
class GatewayConfig:
    """The robot TCP gateway, its main port and the pool of per-robot ports."""

    host: str = setting(Text(min_len=1), default="0.0.0.0", doc="the gateway's listen address")
    main_port: int = setting(
        Integer(1024, 65535), default=18080, doc="where robots say hello and get their own port"
    )
    pool_ports: tuple[int, int] = setting(
        PortRange(),
        default=(18081, 18090),
        doc="the per-robot ports handed out; must not contain `main_port`",
    )
    handshake_timeout_s: float = setting(
        Number(positive=True), default=3.0, doc="a robot must say hello within this"
    )
    heartbeat_s: float = setting(
        Number(positive=True), default=0.5, doc="how often the gateway and a robot ping each other"
    )
    link_timeout_s: float = setting(
        Number(positive=True),
        default=1.5,
        doc="a link silent this long is dead; more than `heartbeat_s`",
    )
    drive_hz: float = setting(
        Number(positive=True),
        default=30.0,
        doc="drive commands sent to one robot per second at most (latest wins)",
    )

    @property
    def pool_first(self) -> int:
        """The first port of the pool."""
        return self.pool_ports[0]

    @property
    def pool_last(self) -> int:
        """The last port of the pool (inclusive)."""
        return self.pool_ports[1]


@config_table
class TrackingConfig:
    """Fusion of camera poses and wheel odometry."""

    stale_after_s: float = setting(
        Number(positive=True), default=1.0, doc="a track with no input this long goes stale"
    )
    gate_sigma: float = setting(
        Number(positive=True), default=4.0, doc="Mahalanobis gate for camera poses, in sigmas"
    )


@config_table
class MissionsConfig:
    """Path missions (microcontroller API segments, server-side following), drawing."""

    segment_size: int = setting(
        Integer(1, 256), default=8, doc="goal path points per segment on the microcontroller API"
    )
    dt_s: float = setting(
        Number(positive=True), default=0.5, doc="time between a segment's points, seconds"
    )
    area_m: tuple[float, float, float, float] | None = setting(
        Rectangle(),
        default=None,
        default_doc="the `corner_markers` rectangle, else none",
        doc="mission goal points must lie inside",
    )
    paper_m: tuple[float, float, float, float] | None = setting(
        Rectangle(),
        default=None,
        default_doc="`area_m`",
        doc="the drawing's paper, inside the area",
    )
    speed_m_s: float = setting(
        Number(positive=True), default=0.15, doc="path-following cruise speed, m/s"
    )
    control_hz: float = setting(
        Number(2.0, 100.0, positive=True),
        default=20.0,
        doc="path-following control cycles a second",
    )
    safety_distance_m: float = setting(
        Number(positive=True),
        default=0.2,
        doc="robot centres never come closer (barrier certificate; +5 cm for path reservations)",
    )
    command_latency_s: float = setting(
        Number(0.0, 1.0, above="s is more than 1 s"),
        default=0.05,
        doc="how long a drive command takes to act, compensated by prediction",
    )
    lost_after_s: float = setting(
        Number(positive=True),
        default=0.3,
        doc="no camera pose for this long: the marker counts as lost",
    )
    # What a mission file (an upload or --mission) may cost to read: arena.missions.files.
    max_file_bytes: int = setting(
        Integer(1024, 256 * MIB),
        default=4 * MIB,
        default_doc="`4194304` (4 MiB)",
        doc="the largest mission file (upload or `--mission`); the upload route's body cap",
    )
    max_file_unzipped_bytes: int = setting(
        Integer(1024, 1024 * MIB),
        default=64 * MIB,
        default_doc="`67108864` (64 MiB)",
        doc="what an `.xlsx` may unpack to, each member and in all, as its zip directory declares",
    )
    max_file_rows: int = setting(
        Integer(2, 1_048_576),
        default=160_000,
        doc="rows (blank ones included) or JSON points a mission file may have",
    )
    max_file_cells: int = setting(
        Integer(4, 100_000_000),
        default=2_000_000,
        doc="rows x columns a sheet may declare (`<dimension ref>`)",
    )
    parse_timeout_s: float = setting(
        Number(0.5, 600.0, positive=True),
        default=10.0,
        doc="a mission file's parse running longer is abandoned and its worker killed",
    )


@config_table
class GameBounds:
    """The playing field's rectangle, metres in the world frame."""

    x_min: float = required(Number(), doc="left edge")
    y_min: float = required(Number(), doc="bottom edge")
    x_max: float = required(Number(), doc="right edge, more than `x_min`")
    y_max: float = required(Number(), doc="top edge, more than `y_min`")


@config_table
class ObstacleConfig:
    """A virtual obstacle, a box or a cylinder."""

    type: str = required(Choice(("box", "cylinder")), doc="`box` or `cylinder`")
    position: tuple[float, float] = required(Point(), doc="its centre, inside `game.bounds_m`")
    size: tuple[float, float] = required(
        Size(), doc="a box's `[x, y]` sides; a cylinder's diameter (one number)"
    )
    height: float = setting(Number(positive=True), default=0.3, doc="metres")

    @property
    def x(self) -> float:
        """The centre's x."""
        return self.position[0]

    @property
    def y(self) -> float:
        """The centre's y."""
        return self.position[1]

    @property
    def size_x(self) -> float:
        """The side along x (a cylinder's diameter)."""
        return self.size[0]

    @property
    def size_y(self) -> float:
        """The side along y (a cylinder's diameter)."""
        return self.size[1]


@config_table
class GameConfig:
    """Where the game is played and the numbers of its rules."""

    bounds_m: tuple[float, float, float, float] = required(
        Extent(GameBounds),
        default_doc="the `corner_markers` rectangle; with `camera` the camera's footprint;"
        " required with `origin_marker`",
        doc="`{ x_min, y_min, x_max, y_max }`: the playing field (an `origin_marker` arena"
        ' without `[game]` has no game; with `world.frame = "camera"` the largest floor'
        " rectangle the camera sees whole, see [The camera frame](#the-camera-frame))",
    )
    obstacles: tuple[ObstacleConfig, ...] = setting(
        TableList(ObstacleConfig),
        default=(),
        doc="the field's virtual obstacles: zombies keep off them and they stop bullets",
    )
    spawn_min_distance_m: float = setting(
        Number(positive=True), default=0.8, doc="zombies never appear closer to a robot"
    )
    tick_hz: float = setting(Number(low=1.0), default=30.0, doc="the game loop's rate")
    lives: int = setting(Integer(1, 99), default=3, doc="lives per player")
    invulnerable_s: float = setting(Number(positive=True), default=2.0, doc="grace after a hit")
    countdown_s: float = setting(
        Number(positive=True),
        default=30.0,
        doc="lobby countdown after the first ready player (the operator can change it)",
    )
    round_pause_s: float = setting(Number(positive=True), default=5.0, doc="pause between rounds")
    difficulty: str = setting(
        Choice(DIFFICULTIES), default="normal", doc="the operator can change it"
    )
    max_players: int = setting(Integer(1, 10), default=10, doc="players per game")
    fire_cooldown_s: float = setting(
        Number(positive=True), default=0.4, doc="time between two shots of a player"
    )
    bullet_speed_m_s: float = setting(Number(positive=True), default=2.5, doc="m/s")
    bullet_range_m: float = setting(Number(positive=True), default=3.0, doc="metres")
    robot_radius_m: float = setting(
        Number(positive=True), default=0.08, doc="a robot's size for hits and pickups"
    )
    jolt_wheel_rad_s: float = setting(
        Number(positive=True), default=8.0, doc="the wheel speed of the jolt a hit gives the robot"
    )
    jolt_s: float = setting(Number(positive=True), default=0.2, doc="how long that jolt lasts")
    frozen_out_s: float = setting(
        Number(positive=True),
        default=30.0,
        doc="a frozen player (link down, pose stale) is out after this",
    )
    away_out_s: float = setting(
        Number(positive=True), default=30.0, doc="a player whose browser left is out after this"
    )
    # Seats (arena.access.seats): per client address; 127.0.0.1 and ::1 are not limited.
    max_seats_per_address: int = setting(
        Integer(1, 10),
        default=1,
        doc="seats (robots) one client address holds; 127.0.0.1 and ::1 are not limited",
    )
    ready_timeout_s: float = setting(
        Number(positive=True),
        default=60.0,
        doc="a seat whose player has not said ready this long (lobby open) goes back",
    )
    kick_cooldown_s: float = setting(
        Number(positive=True),
        default=60.0,
        doc="a kicked or never-ready browser, and its address, wait this long before a Start",
    )
    # Not a key: world.frame "camera" without bounds_m, so the camera's footprint replaces
    # bounds_m (provisional until then) each time the frame locks.
    bounds_from_camera: bool = False


@config_table
class RecordingConfig:
    """MCAP recordings of poses, drive commands and the game ([recording.md](recording.md)): the
    folder, the rotation of files and the limits of what is kept."""

    dir: Path = required(
        FilePath(of_file=False),
        default_doc="none: nothing is recorded",
        doc="where `arena serve` writes MCAP recordings; relative to `server.data_dir`",
    )
    max_file_mb: float = setting(
        Number(1.0, 65536.0, positive=True), default=256.0, doc="a file is closed at this size"
    )
    max_file_minutes: float = setting(
        Number(0.1, 1440.0, positive=True), default=30.0, doc="a file is closed at this age"
    )
    max_total_mb: float = setting(
        Number(1.0, 2.0**22, positive=True),
        default=2048.0,
        doc="the oldest files are deleted past this total; at least `max_file_mb`",
    )
    max_age_days: float = setting(
        Number(0.001, 3650.0, positive=True), default=14.0, doc="older files are deleted"
    )
    snapshot_hz: float = setting(
        Number(0.1, 60.0, positive=True), default=5.0, doc="game snapshots recorded a second"
    )
    camera_fps: float = setting(
        Number(0.0, 30.0),
        default=0.0,
        default_doc="0: no camera frames",
        doc="JPEG frames a second recorded per camera, as received: each overhead camera's and "
        "each robot's own (while someone watches it); they count against the size limits",
    )
    queue_mb: float = setting(
        Number(1.0, 1024.0, positive=True),
        default=64.0,
        doc="camera frames waiting for the disk at most; past it frames are dropped (counted)",
    )

    def directory(self, data_dir: Path) -> Path:
        """The folder itself: `dir` as given when absolute, else inside `data_dir`."""
        return self.dir if self.dir.is_absolute() else data_dir / self.dir


@config_table
class LeagueConfig:
    """Several arenas on one PostgreSQL (`database.url`): each stores its games under its name,
    and its kiosk shows its own boards beside the league's."""

    arena: str | None = setting(
        Text(min_len=1, max_len=64),
        default=None,
        default_doc="none: no league, the boards hold every game in the database",
        doc="this arena's name in the league, on every game it stores",
    )


def _redis_url_problem(url: str) -> str | None:
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in ("redis", "rediss", "unix") or not rest:
        return "must be a redis://host:port/db, rediss://… or unix://… URL"
    return None


@config_table
class HubConfig:
    """The browsers' Socket.IO connections: how long a silent one is kept, and spectators in
    other processes ([deployment.md](deployment.md#spectators-over-redis)): the public pushes of
    `/state` and `/kiosk` go through Redis to `arena spectate`."""

    silent_client_s: float = setting(
        Number(1.0, 60.0),
        default=3.0,
        doc="a browser not heard from for this long (its answer to a ping overdue) is cut, so a "
        "vanished phone's connection and seat come back quickly; a longer value only keeps a "
        "browser on a starved machine",
    )

    redis_url: str | None = setting(
        Text(min_len=8, max_len=2048, check=_redis_url_problem, shown="a redis:// URL"),
        default=None,
        secret=True,
        default_doc="none: no spectator processes",
        doc="the Redis the arena publishes to and `arena spectate` listens on",
    )


@dataclass(frozen=True)
class ArenaConfig:
    """The whole validated configuration, loaded once at the entry point and passed down."""

    path: Path
    dictionary: str
    server: ServerConfig
    database: DatabaseConfig
    world: WorldConfig
    cameras: tuple[CameraConfig, ...]
    robots: tuple[RobotConfig, ...]
    gateway: GatewayConfig
    tracking: TrackingConfig
    missions: MissionsConfig
    game: GameConfig | None = None  # None: no [game] table and no corner_markers or camera
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    recording: RecordingConfig | None = None  # None: nothing is recorded
    hub: HubConfig = field(default_factory=HubConfig)
    league: LeagueConfig = field(default_factory=LeagueConfig)

    def robot(self, name: str) -> RobotConfig | None:
        """The robot called `name`, or None."""
        return next((r for r in self.robots if r.name == name), None)

    def arena_size_m(self) -> tuple[float, float]:
        """The arena's width and height: the `corner_markers` rectangle's, else the game bounds'
        size, else (0, 0)."""
        world = self.world
        if world.frame == "corner_markers" and world.width_m and world.height_m:
            return (world.width_m, world.height_m)
        if self.game is not None:
            x_min, y_min, x_max, y_max = self.game.bounds_m
            return (x_max - x_min, y_max - y_min)
        return (0.0, 0.0)


TOP_LEVEL: dict[str, Kind[Any]] = {
    "markers": Table(MarkersConfig),
    "world": Table(WorldConfig),
    "cameras": TableList(CameraConfig),
    "robots": TableList(RobotConfig),
    "server": Table(ServerConfig),
    "operator": Table(OperatorConfig),
    "database": Table(DatabaseConfig),
    "gateway": Table(GatewayConfig),
    "tracking": Table(TrackingConfig),
    "missions": Table(MissionsConfig),
    "game": Table(GameConfig),
    "recording": Table(RecordingConfig),
    "hub": Table(HubConfig),
    "league": Table(LeagueConfig),
}
"""The top-level tables and arrays of tables of arena.toml, in the reference's order."""
