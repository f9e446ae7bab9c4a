"""Request guards in front of every route: Host names (DNS rebinding), cross-site writes, slow bodies.

- Host: a request must name the server by an address it listens on, a localhost name or one of
  `[server] allowed_hosts` (as Django's ALLOWED_HOSTS); a page on an attacker's domain that
  resolves to this server is refused, for HTTP and Socket.IO alike.
- Writes (POST, PUT, PATCH, DELETE): a browser's `Origin`, when sent, must be this server, and the
  body may not be a form type (a cross-site page can send those without asking the server first).
  The microcontroller API takes whatever its clients send, but only same-origin or no Origin.
- Bodies: a request that declares a body larger than its route takes (Content-Length over its
  path's `BodyCaps` entry) is answered 413 before anything else runs, and its connection is
  closed; the route reads the body with the same cap (a chunked body declares nothing); a request
  with a body must arrive, and be answered, within BODY_TIMEOUT_S (the answer's part of it ends
  when the route has read the body whole).
"""

from __future__ import annotations

import asyncio
import ipaddress
from collections.abc import Iterable

from aiohttp import web
from aiohttp.typedefs import Handler, Middleware
from multidict import CIMultiDictProxy

from arena.jsonapi import BODY_ARRIVED, BodyCaps

LOCAL_NAMES = frozenset({"localhost", "127.0.0.1", "::1", "localhost.localdomain"})
UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})
FORM_TYPES = frozenset({"application/x-www-form-urlencoded", "multipart/form-data", "text/plain"})
# Microcontrollers send what their HTTP library sends; Socket.IO polling posts text/plain and
# checks its own Origin.
ANY_BODY_PREFIXES = ("/agentsLocal/", "/agentReady/", "/socket.io/")
BODY_TIMEOUT_S = 5.0
MAX_BODY_BYTES = 1024 * 1024  # the app's client_max_size: any route without a cap of its own


def host_name(host_header: str) -> str:
    """The name part of a Host header (no port, no IPv6 brackets), lower case."""
    host = host_header.strip().lower()
    if host.startswith("["):
        return host[1 : host.find("]")] if "]" in host else host
    if host.count(":") == 1:
        host = host.split(":", 1)[0]
    return host.rstrip(".")


def host_allowed(name: str, allowed: Iterable[str], own_address: str | None) -> bool:
    """Whether `name` (from host_name) may be used to reach this server.

    Allowed: localhost names, the address the connection came in on, every entry of
    `allowed` (`"*"` allows any name, `".example.org"` that domain and its subdomains).
    """
    if name in LOCAL_NAMES or (own_address is not None and name == own_address.lower()):
        return True
    try:
        if ipaddress.ip_address(name).is_loopback:
            return True
    except ValueError:
        pass
    for entry in allowed:
        if entry == "*" or entry == name:
            return True
        if entry.startswith(".") and (name == entry[1:] or name.endswith(entry)):
            return True
    return False


def _local_address(request: web.Request) -> str | None:
    """The server address this request's connection arrived at."""
    transport = request.transport
    sockname = transport.get_extra_info("sockname") if transport is not None else None
    return str(sockname[0]) if isinstance(sockname, tuple) and sockname else None


def host_check(allowed_hosts: Iterable[str]) -> Middleware:
    """Middleware refusing (400) requests whose Host the server does not answer to."""
    allowed = tuple(allowed_hosts)

    @web.middleware
    async def check_host(request: web.Request, handler: Handler) -> web.StreamResponse:
        """Pass requests that name this server; refuse the others with a JSON 400."""
        header = request.headers.get("Host")
        if header is not None:
            name = host_name(header)
            if not host_allowed(name, allowed, _local_address(request)):
                return web.json_response(
                    {
                        "error": f"host {name[:64]!r} is not served here "
                        "(add it to [server] allowed_hosts)"
                    },
                    status=400,
                )
        return await handler(request)

    return check_host


def cross_site_reason(
    method: str, path: str, headers: CIMultiDictProxy[str], scheme: str, host: str
) -> str | None:
    """Why a write request looks cross-site and is refused, or None when it may pass."""
    if method not in UNSAFE_METHODS:
        return None
    origin = headers.get("Origin")
    if origin is not None and origin.lower() != f"{scheme}://{host}".lower():
        return f"cross-site request from origin {origin[:100]!r} refused"
    if path.startswith(ANY_BODY_PREFIXES):
        return None
    content_type = headers.get("Content-Type", "").split(";", 1)[0].strip().lower()
    if content_type in FORM_TYPES:
        return f"content type {content_type!r} is not accepted here; send application/json"
    return None


@web.middleware
async def same_origin_writes(request: web.Request, handler: Handler) -> web.StreamResponse:
    """Refuse cross-site writes: a foreign Origin (403) or a form content type (415)."""
    reason = cross_site_reason(
        request.method, request.path, request.headers, request.scheme, request.host
    )
    if reason is not None:
        status = 403 if reason.startswith("cross-site") else 415
        return web.json_response({"error": reason}, status=status)
    return await handler(request)


@web.middleware
async def body_deadline(request: web.Request, handler: Handler) -> web.StreamResponse:
    """A request with a body gets BODY_TIMEOUT_S to send it and be answered (408 after), unless
    its route read the body whole in time (arena.jsonapi.read_body ends the deadline there:
    what the route then does is bounded by its own limits, as a mission file's parse is)."""
    if not request.body_exists:
        return await handler(request)
    try:
        async with asyncio.timeout(BODY_TIMEOUT_S) as deadline:
            request[BODY_ARRIVED] = lambda: deadline.reschedule(None)
            return await handler(request)
    except TimeoutError:
        response = web.json_response(
            {"error": f"the request body did not arrive within {BODY_TIMEOUT_S:g} s"}, status=408
        )
        response.force_close()
        return response


def declared_size_cap(caps: BodyCaps) -> Middleware:
    """Middleware answering 413 (and closing) to a request whose Content-Length is over the cap
    of its path. Nothing is read or made for such a body; the outermost middleware, so nothing
    else runs for it either."""

    @web.middleware
    async def refuse_oversized(request: web.Request, handler: Handler) -> web.StreamResponse:
        """Refuse a declared body over the path's cap; pass everything else."""
        length = request.content_length
        if length is not None:
            cap = caps.of(request.path)
            if length > cap:
                response = web.json_response(
                    {"error": f"a body of {length} bytes is over the {cap} accepted here"},
                    status=413,
                )
                response.force_close()
                return response
        return await handler(request)

    return refuse_oversized
