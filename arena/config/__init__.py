"""The arena's configuration: `load_config` once at the entry point, frozen dataclasses passed down.

`types` holds the dataclasses, `tables` the typed TOML readers, `load` the arena.toml rules and
`calibration` the one reader of camera calibration files.
"""

from arena.config.load import check_calibration_file, load_config, parse_config, port_clash
from arena.config.tables import ConfigError
from arena.config.types import (
    ArenaConfig,
    CameraConfig,
    CameraOffset,
    CornerMarkers,
    DatabaseConfig,
    GameConfig,
    GatewayConfig,
    MissionsConfig,
    ObstacleConfig,
    OperatorConfig,
    RobotConfig,
    ServerConfig,
    TrackingConfig,
    WorldConfig,
)

__all__ = [
    "ArenaConfig",
    "CameraConfig",
    "CameraOffset",
    "ConfigError",
    "CornerMarkers",
    "DatabaseConfig",
    "GameConfig",
    "GatewayConfig",
    "MissionsConfig",
    "ObstacleConfig",
    "OperatorConfig",
    "RobotConfig",
    "ServerConfig",
    "TrackingConfig",
    "WorldConfig",
    "check_calibration_file",
    "load_config",
    "parse_config",
    "port_clash",
]
