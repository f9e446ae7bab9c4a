"""The one emitter over real Socket.IO: senders in two namespaces, a failing one, a budget, removal."""

from __future__ import annotations

import asyncio

import socketio
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.hub.emitter import Emitter


class _Sender:
    """Sends each queued value as `value` to its namespace; `fail` makes the next flush raise."""

    def __init__(self, emitter: Emitter, namespace: str, again: float | None = None) -> None:
        """Nothing queued."""
        self.emitter, self.namespace, self.again = emitter, namespace, again
        self.queued: list[int] = []
        self.flushes = 0
        self.fail = False
        self.closed = False

    def put(self, value: int) -> None:
        """What a bus callback does: keep the value and wake the emitter."""
        self.queued.append(value)
        self.emitter.wake()

    async def flush(self) -> float | None:
        """Send every queued value; ask to be flushed again after `again` while it is set."""
        self.flushes += 1
        if self.fail:
            self.fail = False
            raise RuntimeError("this sender broke")
        queued, self.queued = self.queued, []
        for value in queued:
            await self.emitter.emit("value", value, self.namespace)
        return self.again

    def close(self) -> None:
        """Removed from the emitter."""
        self.closed = True


async def _served() -> tuple[socketio.AsyncServer, TestServer]:
    """A Socket.IO server on loopback accepting /a and /b."""
    sio = socketio.AsyncServer(async_mode="aiohttp", logger=False, namespaces=["/a", "/b"])
    app = web.Application()
    sio.attach(app)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    return sio, server


async def test_one_task_serves_every_namespace_and_one_broken_sender_stops_nobody() -> None:
    sio, server = await _served()
    emitter = Emitter(sio)
    a, b = _Sender(emitter, "/a"), _Sender(emitter, "/b")
    emitter.add(a)
    emitter.add(b)
    await emitter.start()
    client = socketio.AsyncClient()
    got: dict[str, asyncio.Queue] = {"/a": asyncio.Queue(), "/b": asyncio.Queue()}
    for namespace, queue in got.items():
        client.on("value", queue.put_nowait, namespace=namespace)
    try:
        await client.connect(str(server.make_url("/")), namespaces=["/a", "/b"],
                             transports=["websocket"])  # fmt: skip
        a.fail = True
        a.put(1)
        b.put(2)
        assert await asyncio.wait_for(got["/b"].get(), 5) == 2  # /a's error did not stop /b
        assert emitter.errors == 1
        a.put(3)
        arrived = [await asyncio.wait_for(got["/a"].get(), 5) for _ in range(2)]
        assert arrived == [1, 3]  # /a goes on after it, and what it had kept is not lost
    finally:
        await client.disconnect()
        await emitter.stop()
        await server.close()
    assert a.closed and b.closed


async def test_a_sender_that_asks_is_flushed_again_unwoken_and_a_removed_one_never() -> None:
    sio, server = await _served()
    emitter = Emitter(sio)
    budgeted = _Sender(emitter, "/a", again=0.05)
    other = _Sender(emitter, "/b")
    remove = emitter.add(budgeted)
    emitter.add(other)
    await emitter.start()
    try:
        await asyncio.sleep(0.5)
        assert budgeted.flushes >= 5  # no wake since start: the delay it returned brought it back
        remove()
        assert budgeted.closed and not other.closed
        flushed = budgeted.flushes
        other.put(1)
        await asyncio.sleep(0.3)
        assert budgeted.flushes == flushed
        assert other.flushes >= 2
    finally:
        await emitter.stop()
        await server.close()


async def test_spawned_work_runs_beside_the_flushes_and_stop_cancels_it() -> None:
    sio, server = await _served()
    emitter = Emitter(sio)
    sender = _Sender(emitter, "/a")
    emitter.add(sender)
    await emitter.start()
    slow_started, cancelled = asyncio.Event(), asyncio.Event()

    async def slow() -> None:
        """A database query that takes its time."""
        slow_started.set()
        try:
            await asyncio.sleep(60)
        except asyncio.CancelledError:
            cancelled.set()
            raise

    try:
        emitter.spawn(slow(), "slow")
        await asyncio.wait_for(slow_started.wait(), 5)
        flushed = sender.flushes
        sender.put(1)
        for _ in range(50):
            if sender.flushes > flushed:
                break
            await asyncio.sleep(0.01)
        assert sender.flushes > flushed  # the slow work holds back no flush
    finally:
        await emitter.stop()
        await server.close()
    assert cancelled.is_set()
