"""The arena's configuration: `load_config` once at the entry point, frozen dataclasses passed down.

`types` declares every key once (the frozen dataclasses, with each key's kind, default and doc),
`schema` the kinds and the reader made from those declarations, `tables` the typed TOML readers,
`load` the rules that tie keys together, `layers` the flags and `ARENA_*` variables that win over
the file, `docs` the reference page made from the declarations, and `calibration` the one reader
of camera calibration files.
"""

from arena.config.layers import load_layered, without_file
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
    RecordingConfig,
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
    "RecordingConfig",
    "RobotConfig",
    "ServerConfig",
    "TrackingConfig",
    "WorldConfig",
    "check_calibration_file",
    "load_config",
    "load_layered",
    "parse_config",
    "port_clash",
    "without_file",
]
