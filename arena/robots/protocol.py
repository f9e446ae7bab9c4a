"""The robot wire protocol: newline-delimited JSON framing, message encoding and validation."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from arena.model.numbers import NumberError, finite_number

PROTOCOL_VERSION = 1
MAX_LINE_BYTES = 64 * 1024
MAX_WHEEL_SPEED_SANITY = 1000.0  # rad/s; anything beyond is a broken sender, not a fast robot
MAX_NAME_LEN = 64

ROBOT_TYPES = frozenset({"hello", "odometry", "status", "pong"})


class ProtocolError(ValueError):
    """A line that breaks the protocol; the message is the reason sent back to the peer."""


@dataclass(frozen=True)
class Hello:
    """A robot's `hello`, on the main port (with token) or on a pool port (with session)."""

    robot: str
    protocol: int
    token: str | None
    session: str | None


@dataclass(frozen=True)
class Odometry:
    """A robot's wheel speeds (rad/s) at its own clock time `t`."""

    t: float
    omega_left: float
    omega_right: float


@dataclass(frozen=True)
class Status:
    """Free-form robot status; `battery` (volts) is the one field the server reads."""

    battery: float | None


@dataclass(frozen=True)
class Pong:
    """A robot's answer to `ping`, echoing the ping's `id` when it had one."""

    ping_id: int | None = None


RobotMessage = Hello | Odometry | Status | Pong


def encode(message: dict[str, Any]) -> bytes:
    """One message as a compact JSON line."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False).encode() + b"\n"


def error_line(reason: str) -> bytes:
    """The line that tells a peer what it did wrong."""
    return encode({"type": "error", "reason": reason})


def parse_line(line: bytes) -> RobotMessage:
    """Decode and validate one line (without its newline) from a robot."""
    data = _json_object(line)
    kind = data.get("type")
    if not isinstance(kind, str):
        raise ProtocolError("message needs a string 'type'")
    parse = _PARSERS.get(kind)
    if parse is None:
        raise ProtocolError(f"unknown message type {kind[:32]!r}")
    return parse(data)


def _json_object(line: bytes) -> dict[str, Any]:
    """The line as a JSON object; ProtocolError when it is not UTF-8, not JSON or no object."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError:
        raise ProtocolError("line is not UTF-8") from None
    try:
        data = json.loads(text, parse_constant=_reject_constant)
    except (ValueError, RecursionError):
        raise ProtocolError("line is not valid JSON") from None
    if not isinstance(data, dict):
        raise ProtocolError("message must be a JSON object")
    return data


def _odometry(data: dict[str, Any]) -> Odometry:
    return Odometry(
        t=_number(data, "t"),
        omega_left=_wheel(data, "omega_left"),
        omega_right=_wheel(data, "omega_right"),
    )


def _pong(data: dict[str, Any]) -> Pong:
    ping_id = data.get("id")
    if ping_id is not None and (isinstance(ping_id, bool) or not isinstance(ping_id, int)):
        raise ProtocolError("pong 'id' must be an integer")
    return Pong(ping_id)


def _status(data: dict[str, Any]) -> Status:
    battery = data.get("battery")
    if battery is not None:
        battery = _number(data, "battery")
        if not 0.0 <= battery <= 100.0:
            raise ProtocolError("battery must be within 0..100 volts")
    return Status(battery=battery)


def _hello(data: dict[str, Any]) -> Hello:
    """Validate a hello message's robot name, protocol version, token and session."""
    robot = data.get("robot")
    if not isinstance(robot, str) or not 1 <= len(robot) <= MAX_NAME_LEN:
        raise ProtocolError("hello needs 'robot', a name of 1-64 characters")
    protocol = data.get("protocol", PROTOCOL_VERSION)
    if isinstance(protocol, bool) or not isinstance(protocol, int):
        raise ProtocolError("'protocol' must be an integer")
    if protocol != PROTOCOL_VERSION:
        raise ProtocolError(f"protocol {protocol} is not supported (server speaks 1)")
    token = data.get("token")
    if token is not None and (not isinstance(token, str) or len(token) > 256):
        raise ProtocolError("'token' must be a string of at most 256 characters")
    session = data.get("session")
    if session is not None and (not isinstance(session, str) or len(session) > 64):
        raise ProtocolError("'session' must be a string of at most 64 characters")
    return Hello(robot=robot, protocol=protocol, token=token, session=session)


# Message type -> its validator.
_PARSERS: dict[str, Callable[[dict[str, Any]], RobotMessage]] = {
    "odometry": _odometry,
    "pong": _pong,
    "status": _status,
    "hello": _hello,
}


def _reject_constant(name: str) -> Any:
    """json.loads hook that refuses NaN and Infinity."""
    raise ValueError(f"{name} is not JSON")


def _number(data: dict[str, Any], key: str) -> float:
    """Read a finite, non-boolean number from the message; ProtocolError otherwise."""
    try:
        return finite_number(data.get(key))
    except NumberError as err:
        raise ProtocolError(f"'{key}' {err}") from None


def _wheel(data: dict[str, Any], key: str) -> float:
    """Read a wheel speed in rad/s, refusing values beyond the sanity limit."""
    value = _number(data, key)
    if abs(value) > MAX_WHEEL_SPEED_SANITY:
        raise ProtocolError(f"'{key}' is beyond {MAX_WHEEL_SPEED_SANITY:g} rad/s")
    return value


class LineFramer:
    """Splits a byte stream into lines; an overlong line is reported once and then skipped.

    Memory stays bounded by `max_bytes` whatever the peer sends (a 10 MB line never buffers).
    """

    OVERLONG = object()
    """Yielded in place of a line that exceeded the limit."""

    def __init__(self, max_bytes: int = MAX_LINE_BYTES) -> None:
        """Create an empty framer for lines of at most `max_bytes`."""
        self._max = max_bytes
        self._buffer = bytearray()
        self._skipping = False

    @property
    def pending(self) -> int:
        """Bytes held of a line not yet complete."""
        return len(self._buffer)

    def feed(self, data: bytes) -> list[bytes | object]:
        """Add received bytes; return the complete lines (and OVERLONG markers) in order."""
        out: list[bytes | object] = []
        start = 0
        while True:
            end = data.find(b"\n", start)
            if end < 0:
                break
            if self._skipping:
                self._skipping = False
            elif len(self._buffer) + end - start > self._max:
                out.append(self.OVERLONG)
            else:
                self._buffer += data[start:end]
                line = bytes(self._buffer).rstrip(b"\r")
                if line.strip():
                    out.append(line)
            self._buffer.clear()
            start = end + 1
        rest = len(data) - start
        if self._skipping:
            return out
        if len(self._buffer) + rest > self._max:
            # Report now, then drop bytes until the next newline.
            out.append(self.OVERLONG)
            self._buffer.clear()
            self._skipping = True
        else:
            self._buffer += data[start:]
        return out
