"""One camera capture shared by every viewer: a live producer rendered at a fixed rate on demand.

The capture runs only while someone watches (`SharedCapture`, which the relayed capture of
arena.sim.ipwebcam.relayed shares). Each frame is produced in a worker thread from the world as
it is at the capture time (`produce(t)`, e.g. simulated robot poses at t, the middle of the
exposure) and published `latency_s` after that time, like a phone whose frames reach the network
a little after the exposure. Viewers get the latest frame only: a slow viewer skips frames, it
never makes the capture queue them.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import AsyncGenerator, Callable
from dataclasses import dataclass
from typing import Protocol

from arena.tasks import start_task, stop_tasks

LOG = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class CapturedFrame:
    """A published frame: its number (from 1), JPEG bytes and capture time (time.monotonic)."""

    seq: int
    data: bytes
    t: float


class Capture(Protocol):
    """What a camera serves its viewers from: a live capture, or a relayed one
    (arena.sim.ipwebcam.relayed)."""

    latest: CapturedFrame | None
    produced: int

    @property
    def viewers(self) -> int: ...

    def frames(self) -> AsyncGenerator[CapturedFrame, None]: ...

    async def snapshot(self) -> CapturedFrame: ...

    async def stop(self) -> None: ...


class SharedCapture:
    """One capture for every viewer: `_run()` goes while at least one iterates `frames()`, and
    each gets the latest frame `_show`n (a slow one skips frames, it never makes them queue)."""

    _name = "capture"

    def __init__(self) -> None:
        self._fresh = asyncio.Event()  # set, and replaced, on every frame shown
        self._task: asyncio.Task[None] | None = None
        self._viewers = 0
        self._stops = 0  # viewers of an earlier run end when it stops
        self.latest: CapturedFrame | None = None
        self.produced = 0

    @property
    def viewers(self) -> int:
        """How many subscribers are watching now."""
        return self._viewers

    async def frames(self) -> AsyncGenerator[CapturedFrame, None]:
        """Every new frame while the caller iterates (the latest one when it falls behind)."""
        self._viewers += 1
        if self._task is None or self._task.done():
            self._task = start_task(self._run(), self._name)
        seen = self.latest.seq if self.latest is not None else 0
        stops = self._stops
        try:
            while stops == self._stops:
                frame = self.latest
                if frame is None or frame.seq <= seen:
                    await self._fresh.wait()
                    continue
                seen = frame.seq
                yield frame
        finally:
            self._viewers -= 1
            if self._viewers == 0:
                await self.stop()

    async def stop(self) -> None:
        """Stop capturing; the viewers still iterating are ended (the camera stops)."""
        self._stops += 1
        self._wake()
        task, self._task = self._task, None
        await stop_tasks(task)

    async def _run(self) -> None:
        raise NotImplementedError

    def _show(self, frame: CapturedFrame) -> None:
        """Make a frame the latest and wake every viewer (unless the capture stopped meanwhile
        or a later frame is out already)."""
        if self._task is None or (self.latest is not None and self.latest.seq >= frame.seq):
            return
        self.latest = frame
        self._wake()

    def _wake(self) -> None:
        fresh, self._fresh = self._fresh, asyncio.Event()
        fresh.set()


class LiveCapture(SharedCapture):
    """Calls `produce()` `fps` times a second while at least one viewer is subscribed."""

    _name = "live-capture"

    def __init__(
        self,
        produce: Callable[[float], bytes],
        fps: float,
        latency_s: float = 0.0,
        on_frame: Callable[[int, float], None] | None = None,
    ) -> None:
        """A capture that is not running yet; `on_frame(seq, capture_time)` sees every frame."""
        if not fps > 0 or not latency_s >= 0:
            raise ValueError(f"need fps > 0 and latency_s >= 0, not {fps}, {latency_s}")
        super().__init__()
        self._produce = produce
        self.fps = fps
        self.latency_s = latency_s
        self._on_frame = on_frame
        self._captured = 0
        self.failing = False  # the producer raised on its last call

    async def snapshot(self) -> CapturedFrame:
        """The latest frame while capturing, otherwise one produced now (/shot.jpg, seq 0)."""
        if self._task is not None and self.latest is not None:
            return self.latest
        self.produced += 1
        t = time.monotonic()
        return CapturedFrame(0, await asyncio.to_thread(self._produce, t), t)

    async def _run(self) -> None:
        """Capture on absolute deadlines; a late frame is skipped, not queued."""
        loop = asyncio.get_running_loop()
        period = 1.0 / self.fps
        due = time.monotonic()
        while True:
            t = time.monotonic()
            try:
                data = await asyncio.to_thread(self._produce, t)
            except Exception:  # a broken producer must not end the camera: log, try again
                if not self.failing:
                    LOG.exception("live capture: the frame producer failed")
                self.failing = True
                due = time.monotonic() + period
                await asyncio.sleep(period)
                continue
            self.produced += 1
            self.failing = False
            self._captured += 1
            seq = self._captured
            if self._on_frame is not None:
                self._on_frame(seq, t)
            wait = t + self.latency_s - time.monotonic()
            if wait > 0:
                loop.call_later(wait, self._show, CapturedFrame(seq, data, t))
            else:
                self._show(CapturedFrame(seq, data, t))
            due += period
            now = time.monotonic()
            if now > due:
                due = now  # behind: start the next frame at once, do not catch up in a burst
            await asyncio.sleep(due - now)
