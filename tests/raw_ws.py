"""A websocket to Socket.IO by hand, so tests and bench/hostile.py can misbehave on purpose."""

from __future__ import annotations

import asyncio
import os
import socket


async def raw_socketio(port: int, address: str = "127.0.0.1", rcvbuf: int | None = None):
    """A websocket to Socket.IO by hand (so it can misbehave): returns reader and writer
    after the engine.io open packet."""
    reader, writer = await _websocket(port, address, rcvbuf, "")
    opening = await read_frame(reader)
    assert opening.startswith("0{"), opening
    return reader, writer


async def raw_upgraded_socketio(
    port: int, sid: str, address: str = "127.0.0.1", rcvbuf: int | None = None
):
    """Upgrade the polling session `sid` to a websocket by hand, as a browser does (probe,
    then upgrade): returns reader and writer once the websocket carries the session."""
    reader, writer = await _websocket(port, address, rcvbuf, f"&sid={sid}")
    writer.write(frame("2probe"))
    assert await read_frame(reader) == "3probe"
    writer.write(frame("5"))
    return reader, writer


async def _websocket(port: int, address: str, rcvbuf: int | None, query: str):
    """A websocket handshake to engine.io from `address`; reader and writer after the 101."""
    sock = socket.socket()
    if rcvbuf is not None:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sock.bind((address, 0))
    sock.setblocking(False)
    await asyncio.get_running_loop().sock_connect(sock, ("127.0.0.1", port))
    reader, writer = await asyncio.open_connection(sock=sock)
    writer.write(
        f"GET /socket.io/?EIO=4&transport=websocket{query} HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        "Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Version: 13\r\n"
        "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n".encode()
    )
    head = await reader.readuntil(b"\r\n\r\n")
    assert head.startswith(b"HTTP/1.1 101"), head
    return reader, writer


def frame(text: str) -> bytes:
    """One masked websocket text frame (clients must mask)."""
    return _masked(0x81, text.encode())


def binary_frame(data: bytes) -> bytes:
    """One masked websocket binary frame (a Socket.IO binary attachment)."""
    return _masked(0x82, data)


def _masked(first: int, data: bytes) -> bytes:
    """A final frame of opcode `first` carrying `data`, masked as a client must."""
    mask = os.urandom(4)
    key = (mask * (len(data) // 4 + 1))[: len(data)]
    # XOR as one big integer: a 60 kB attachment masked byte by byte would take milliseconds.
    masked = (int.from_bytes(data, "big") ^ int.from_bytes(key, "big")).to_bytes(len(data), "big")
    if len(data) < 126:
        header = bytes([first, 0x80 | len(data)])
    elif len(data) < 65536:
        header = bytes([first, 0x80 | 126]) + len(data).to_bytes(2, "big")
    else:
        header = bytes([first, 0x80 | 127]) + len(data).to_bytes(8, "big")
    return header + mask + masked


async def read_frame(reader: asyncio.StreamReader) -> str:
    """The payload of the next (unmasked, server-sent) websocket frame."""
    first, second = await reader.readexactly(2)
    length = second & 0x7F
    if length == 126:
        length = int.from_bytes(await reader.readexactly(2), "big")
    elif length == 127:
        length = int.from_bytes(await reader.readexactly(8), "big")
    payload = await reader.readexactly(length)
    return payload.decode(errors="replace") if first & 0x0F == 1 else f"<opcode {first & 0x0F}>"
