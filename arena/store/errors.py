"""Store exceptions, and which database failures are worth retrying."""

from __future__ import annotations

import asyncpg


class ClusterError(RuntimeError):
    """The embedded PostgreSQL cluster cannot be set up, started or stopped; says why and how."""


class MigrationError(RuntimeError):
    """The database schema cannot be brought to the version this code expects."""


class StoreUnavailable(OSError):
    """The database cannot be reached right now (reads fail; writes go to the outbox)."""


# Errors that say "the server is not there (yet)", as opposed to "this statement is wrong":
# connection failures (class 08), shutdown/startup/cancel (57), too many connections (53),
# serialization failures and deadlocks (40).
_TRANSIENT_POSTGRES = (
    asyncpg.PostgresConnectionError,
    asyncpg.exceptions.OperatorInterventionError,
    asyncpg.exceptions.InsufficientResourcesError,
    asyncpg.exceptions.TransactionRollbackError,
)


def is_transient(exc: BaseException) -> bool:
    """True when retrying later may succeed: the database is down, starting or overloaded."""
    if isinstance(exc, OSError | TimeoutError):
        return True
    if isinstance(exc, asyncpg.exceptions.InterfaceError):
        # "connection is closed" / "pool is closing": the connection went away under us.
        return True
    if isinstance(exc, asyncpg.InternalClientError):
        # "cannot switch to state ...; another operation is in progress": the pool's reset of a
        # connection that broke mid-query (PostgreSQL stopped under a running read).
        return True
    return isinstance(exc, _TRANSIENT_POSTGRES)
