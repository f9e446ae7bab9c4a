"""PostgreSQL score store: embedded cluster, migrations, queries and the outbox."""

from __future__ import annotations

from arena.store.cluster import EmbeddedPostgres
from arena.store.errors import ClusterError, MigrationError, StoreUnavailable
from arena.store.models import GameResult, HighScore, Statistics, validate_nickname
from arena.store.service import Store

__all__ = [
    "ClusterError",
    "EmbeddedPostgres",
    "GameResult",
    "HighScore",
    "MigrationError",
    "Statistics",
    "Store",
    "StoreUnavailable",
    "validate_nickname",
]
