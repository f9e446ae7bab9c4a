"""The one shape of a Socket.IO acknowledgement: `{"ok": true, ...}`, or `{"ok": false, "error":
reason}` with the reason in words for the page to show."""

from __future__ import annotations

from typing import Any

Ack = dict[str, Any]


def ok(**fields: Any) -> Ack:
    """Done, with what the page may want to know (`stopped=3`)."""
    return {"ok": True, **fields}


def refused(reason: str) -> Ack:
    """Not done, and why."""
    return {"ok": False, "error": reason}
