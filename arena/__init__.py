"""Arena: camera-tracked robot arenas — localization, robot links, games and missions."""

__version__ = "0.1.0"
