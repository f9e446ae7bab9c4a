"""The JSON API's two rules, kept by every route whatever package it is in: an error is
`{"error": reason}`, and a request body is read whole but never past its cap."""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from aiohttp import web

# Set by the guard's body deadline (arena.http.guard): called once the body is read whole.
BODY_ARRIVED: web.RequestKey[Callable[[], None]] = web.RequestKey("body_arrived")


@dataclass(frozen=True)
class BodyCaps:
    """The largest body each path takes: `routes` keys are exact paths, or prefixes ending in
    "/"; every other path takes `default`."""

    default: int
    routes: Mapping[str, int] = field(default_factory=dict)

    def of(self, path: str) -> int:
        """The cap of `path`."""
        cap = self.routes.get(path)
        if cap is not None:
            return cap
        prefixes = (c for p, c in self.routes.items() if p.endswith("/") and path.startswith(p))
        return next(prefixes, self.default)


def json_error(
    status: type[web.HTTPException], reason: str, headers: dict[str, str] | None = None
) -> web.HTTPException:
    """The HTTP error `status` (a class: web.HTTPNotFound) with the body `{"error": reason}`."""
    return status(text=error_body(reason), content_type="application/json", headers=headers)


def error_body(reason: str) -> str:
    """The one shape of an API error."""
    return json.dumps({"error": reason})


def is_text(data: Any) -> bool:
    """Whether every string in a parsed JSON document is text: JSON's escapes of UTF-16 halves
    can make lone surrogates, which no UTF-8 writer (PostgreSQL, a log file) takes."""
    try:
        json.dumps(data, ensure_ascii=False).encode("utf-8")
    except UnicodeEncodeError:
        return False
    except (ValueError, RecursionError):  # what json.loads made, json.dumps writes back
        return False
    return True


def _size(limit: int) -> str:
    """A cap in words: 1 MiB reads as "1024 KiB", a small one in bytes."""
    return f"{limit // 1024} KiB" if limit > 1024 and limit % 1024 == 0 else f"{limit} bytes"


async def read_body(
    request: web.Request,
    limit: int,
    too_large: type[web.HTTPException] = web.HTTPRequestEntityTooLarge,
) -> bytes:
    """The whole body, refused with `too_large` past `limit` bytes (whatever Content-Length says).

    `content.read(n)` returns what has arrived so far, not the whole body: a microcontroller that
    writes its headers and its body separately must not be read as having sent half of it.
    """
    reason = f"body is larger than {_size(limit)}"
    if request.content_length is not None and request.content_length > limit:
        raise json_error(too_large, reason)
    data = bytearray()
    while len(data) <= limit:
        chunk = await request.content.read(limit + 1 - len(data))
        if not chunk:
            break
        data += chunk
    if len(data) > limit:
        raise json_error(too_large, reason)
    arrived = request.get(BODY_ARRIVED)
    if arrived is not None:
        arrived()
    return bytes(data)


async def read_json_object(
    request: web.Request,
    limit: int,
    too_large: type[web.HTTPException] = web.HTTPRequestEntityTooLarge,
) -> dict[str, Any]:
    """The body as a JSON object (read as `read_body` does); anything else is a 400 saying why."""
    raw = await read_body(request, limit, too_large)
    try:
        data = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise json_error(web.HTTPBadRequest, "body is not UTF-8") from None
    except (ValueError, RecursionError):  # RecursionError: nested too deep
        raise json_error(web.HTTPBadRequest, "body is not valid JSON") from None
    if not is_text(data):
        raise json_error(web.HTTPBadRequest, "body holds a lone surrogate escape: not text")
    if not isinstance(data, dict):
        raise json_error(web.HTTPBadRequest, "body must be a JSON object")
    return data
