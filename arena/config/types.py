"""The frozen dataclasses that a validated arena.toml becomes; arena.config builds them."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from arena.config.recording import RecordingConfig
from arena.model.fpv import CameraMount

UDP_FORMATS = ("json", "seed002")  # a robot's `udp_format`


@dataclass(frozen=True)
class ServerConfig:
    """Where `arena serve` listens and keeps its data."""

    host: str = "127.0.0.1"
    port: int = 8080
    data_dir: Path = Path(".arena")
    log_level: str = "INFO"
    # Host names the server answers to besides its own addresses and localhost (DNS rebinding).
    allowed_hosts: tuple[str, ...] = ()
    max_connections_per_address: int = 64
    # HTTPS: a PEM certificate (its chain after it) and its unencrypted key; both or neither.
    tls_cert: Path | None = None
    tls_key: Path | None = None

    @property
    def scheme(self) -> str:
        """How browsers reach the server: "https" with a certificate, else "http"."""
        return "https" if self.tls_cert is not None else "http"


@dataclass(frozen=True)
class OperatorConfig:
    """The operator's password (`[operator] password`, or ARENA_OPERATOR_PASSWORD, which wins)."""

    password: str | None = field(default=None, repr=False)


@dataclass(frozen=True)
class DatabaseConfig:
    """PostgreSQL: an explicit URL, or None for the embedded private cluster."""

    url: str | None = None


@dataclass(frozen=True)
class CornerMarkers:
    """Ids of the four floor markers of a `corner_markers` world frame."""

    bottom_left: int
    bottom_right: int
    top_left: int
    top_right: int

    def ids(self) -> tuple[int, int, int, int]:
        """The four ids in the order bottom-left, bottom-right, top-left, top-right."""
        return (self.bottom_left, self.bottom_right, self.top_left, self.top_right)


@dataclass(frozen=True)
class WorldConfig:
    """How the world frame is defined (docs/architecture.md, "Frames and units")."""

    frame: str = "origin_marker"
    origin_marker: int = 10
    origin_marker_size_m: float = 0.15
    corner_markers: CornerMarkers | None = None
    corner_marker_size_m: float | None = None
    width_m: float | None = None
    height_m: float | None = None

    def floor_marker_ids(self) -> tuple[int, ...]:
        """Ids of the markers lying on the floor that define the frame."""
        if self.frame == "corner_markers" and self.corner_markers is not None:
            return self.corner_markers.ids()
        return (self.origin_marker,)


@dataclass(frozen=True)
class CameraConfig:
    """One overhead camera."""

    name: str
    source: str
    calibration: Path | None = None
    width: int | None = None
    height: int | None = None
    fps: float | None = None
    focus: float | None = None
    mode: str = "mjpeg"
    loop: bool = False  # replay a video file or image folder from the start (demos)


@dataclass(frozen=True)
class CameraOffset:
    """Where a robot's own camera sits relative to its marker centre (metres)."""

    forward: float = 0.0
    right: float = 0.0
    up: float = 0.0


@dataclass(frozen=True)
class RobotConfig:
    """One robot: its marker, geometry, optional camera and links."""

    name: str
    marker_id: int
    marker_size_m: float
    marker_height_m: float
    wheel_radius_m: float
    wheel_distance_m: float
    agent_id: int
    camera: str | None = None
    camera_calibration: Path | None = None
    camera_offset_m: CameraOffset = field(default_factory=CameraOffset)
    camera_pitch_rad: float = 0.0
    camera_latency_s: float = 0.1
    udp_pose: tuple[str, int] | None = None
    udp_format: str = "json"  # or "seed002": the text list seed 002's robot parses
    token: str | None = field(default=None, repr=False)
    agent_token: str | None = field(default=None, repr=False)  # for the microcontroller API
    # The drawing page's secret for the person at this robot: /draw#token=... draws with it alone.
    draw_token: str | None = field(default=None, repr=False)
    max_wheel_speed_rad_s: float = 20.0

    def camera_mount(self) -> CameraMount:
        """The robot camera's mount in arena.model.fpv's convention (`up` counts from the marker)."""
        o = self.camera_offset_m
        return CameraMount.on_robot(
            o.forward, o.right, o.up, self.marker_height_m, self.camera_pitch_rad
        )


@dataclass(frozen=True)
class GatewayConfig:
    """The robot TCP gateway: main port and the pool of per-robot ports."""

    host: str = "0.0.0.0"
    main_port: int = 18080
    pool_first: int = 18081
    pool_last: int = 18090
    handshake_timeout_s: float = 3.0
    heartbeat_s: float = 0.5
    link_timeout_s: float = 1.5
    drive_hz: float = 30.0  # drive commands sent to one robot per second at most (latest wins)


@dataclass(frozen=True)
class TrackingConfig:
    """Fusion of camera poses and wheel odometry."""

    stale_after_s: float = 1.0
    gate_sigma: float = 4.0


@dataclass(frozen=True)
class MissionsConfig:
    """Path missions (microcontroller API segments; server-side path following) and drawing."""

    segment_size: int = 8
    dt_s: float = 0.5
    area_m: tuple[float, float, float, float] | None = None  # x0, y0, x1, y1: goal points inside
    paper_m: tuple[float, float, float, float] | None = None  # the drawing's paper; default: area
    speed_m_s: float = 0.15
    control_hz: float = 20.0
    safety_distance_m: float = 0.2
    command_latency_s: float = 0.05  # a drive command acts this long after it is sent
    lost_after_s: float = 0.3  # no camera pose for this long: the marker counts as lost


@dataclass(frozen=True)
class ObstacleConfig:
    """A virtual obstacle of the game: a box (size_x by size_y) or a cylinder (diameter)."""

    type: str  # "box" or "cylinder"
    x: float
    y: float
    size_x: float
    size_y: float  # a cylinder's diameter, like size_x
    height: float = 0.3


@dataclass(frozen=True)
class GameConfig:
    """The [game] table: where the game is played and the numbers of its rules."""

    bounds_m: tuple[float, float, float, float]  # x_min, y_min, x_max, y_max
    obstacles: tuple[ObstacleConfig, ...] = ()
    spawn_min_distance_m: float = 0.8
    tick_hz: float = 30.0
    lives: int = 3
    invulnerable_s: float = 2.0
    countdown_s: float = 30.0
    round_pause_s: float = 5.0
    difficulty: str = "normal"
    max_players: int = 10
    fire_cooldown_s: float = 0.4
    bullet_speed_m_s: float = 2.5
    bullet_range_m: float = 3.0
    robot_radius_m: float = 0.08
    jolt_wheel_rad_s: float = 8.0
    jolt_s: float = 0.2
    frozen_out_s: float = 30.0
    away_out_s: float = 30.0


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
    game: GameConfig | None = None  # None: no [game] table and no corner_markers rectangle
    operator: OperatorConfig = field(default_factory=OperatorConfig)
    recording: RecordingConfig | None = None  # None: nothing is recorded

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
