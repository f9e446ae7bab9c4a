"""A phone's constant latency, kept by a process of its own: the demo's robot cameras.

A phone sends each frame a fixed time after its capture whatever the server does. Simulated on
the server's machine, the frame was published by a timer on the demo's event loop, which also
carries the server, the robots and the players: under load the frames went out late (p95 11 ms
in `bench.ar_motion`, where the loop was busy 80% of the time), and a turning robot's overlay
was off by that turn. `RelayedCamera` runs `main` (`python -m arena.sim.ipwebcam.relayed
UPSTREAM --latency S`) in a child: an `IpWebcamSim` whose capture (`RelayedCapture`) reads the
stamped stream of the rendering camera and sends each frame at its capture time plus the
latency, from an event loop with nothing else to do. A frame that reaches the child after that
time is dropped, as a phone of constant latency never sends it late (`late`: how many; with no
latency each goes as it comes). The rendering camera renders only while the child reads it, and
the child reads it only while someone watches.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import signal
import sys
import time
from pathlib import Path

import aiohttp

from arena.sim.ipwebcam.capture import CapturedFrame, SharedCapture
from arena.sim.ipwebcam.server import IpWebcamSim, StreamStyle
from arena.vision.frames import checked_latency
from arena.vision.mjpeg import part_timestamp
from arena.vision.sources_http import MjpegSource

SLACK_S = 0.001  # a frame this much past its time still goes: the loop's own wake-up
# The loop's timers wake up to a millisecond late (epoll counts its timeout in milliseconds): a
# frame's timer fires this much early, and the rest is slept.
EARLY_S = 0.002
_ROOT = Path(__file__).resolve().parents[3]  # where the child imports `arena` from
START_TIMEOUT_S = 30.0
STOP_TIMEOUT_S = 5.0
SHOT_TIMEOUT_S = 5.0


class RelayedCapture(SharedCapture):
    """The capture of an upstream stamped stream, each frame sent `latency_s` after its stamp."""

    _name = "relayed-capture"

    def __init__(self, upstream: str, latency_s: float) -> None:
        super().__init__()
        self.upstream = upstream
        self.latency_s = checked_latency(latency_s)
        self._due: dict[int, asyncio.TimerHandle] = {}  # frames waiting for their time, by seq
        self.late = 0  # frames that came after their time: dropped
        self.unstamped = 0  # frames without a stamp on this machine's clock: dropped

    async def snapshot(self) -> CapturedFrame:
        """The latest frame sent while streaming, else the upstream's shot of now (seq 0)."""
        if self._task is not None and self.latest is not None:
            return self.latest
        async with (
            aiohttp.ClientSession(timeout=aiohttp.ClientTimeout(total=SHOT_TIMEOUT_S)) as http,
            http.get(self.upstream + "/shot.jpg") as response,
        ):
            response.raise_for_status()
            data = await response.read()
            stamp = part_timestamp(response.headers.get("X-Timestamp", ""))
        return CapturedFrame(0, data, time.monotonic() if stamp is None else stamp)

    async def stop(self) -> None:
        for timer in self._due.values():
            timer.cancel()
        self._due.clear()
        await super().stop()

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        seq = self.latest.seq if self.latest is not None else 0
        async for frame in MjpegSource(self.upstream + "/video").frames():
            if not frame.stamped or frame.data is None:
                self.unstamped += 1
                continue
            due = frame.t + self.latency_s
            if self.latency_s > 0 and loop.time() > due + SLACK_S:
                self.late += 1
                continue
            seq += 1
            self._due[seq] = loop.call_at(
                due - EARLY_S, self._publish, due, CapturedFrame(seq, frame.data, frame.t)
            )

    def _publish(self, due: float, frame: CapturedFrame) -> None:
        self._due.pop(frame.seq, None)
        time.sleep(max(0.0, due - time.monotonic()))  # to the microsecond: this loop has time
        self.produced += 1
        self._show(frame)


class RelayedCamera:
    """The child process serving `upstream` (a live `IpWebcamSim` that stamps its frames)
    `latency_s` late, like the phone app (unstamped unless `stamps`)."""

    def __init__(self, upstream: str, latency_s: float, *, stamps: bool = False) -> None:
        self.upstream = upstream
        self.latency_s = checked_latency(latency_s)
        self.stamps = stamps
        self._process: asyncio.subprocess.Process | None = None
        self.port = 0

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    async def start(self) -> str:
        """Start the child and wait until it listens; its base URL."""
        child = (
            f"import sys; sys.path.insert(0, {str(_ROOT)!r});"
            " from arena.sim.ipwebcam.relayed import main; raise SystemExit(main())"
        )
        args = [self.upstream, "--latency", repr(self.latency_s)]
        if self.stamps:
            args.append("--stamps")
        process = self._process = await asyncio.create_subprocess_exec(
            sys.executable, "-c", child, *args, stdin=asyncio.subprocess.PIPE,
            stdout=asyncio.subprocess.PIPE,
        )  # fmt: skip
        assert process.stdout is not None
        try:
            async with asyncio.timeout(START_TIMEOUT_S):
                line = await process.stdout.readline()
            self.port = int(line.split()[-1])
        except (TimeoutError, ValueError, IndexError):
            await self.stop()
            raise RuntimeError(f"the relayed camera of {self.upstream} did not start") from None
        return self.url

    async def stop(self) -> None:
        """Stop the child: it ends when its stdin closes; killed if it does not."""
        process, self._process = self._process, None
        if process is None:
            return
        if process.stdin is not None:
            process.stdin.close()
        try:
            async with asyncio.timeout(STOP_TIMEOUT_S):
                await process.wait()
        except TimeoutError:
            process.kill()
            await process.wait()

    async def __aenter__(self) -> RelayedCamera:
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.stop()


def _run_first() -> None:
    """Ask for the lowest real-time priority (round-robin, 1): a phone has a CPU of its own, and
    at a load average of 4 on 2 cores this process, asleep but for a moment a frame, otherwise
    waited for a core when a frame was due (sent p95 4.5 ms late). Refused (no privilege, not
    Linux), it runs as any other process."""
    if sys.platform != "linux":
        return
    with contextlib.suppress(OSError):
        os.sched_setscheduler(0, os.SCHED_RR, os.sched_param(1))


def main(argv: list[str] | None = None) -> int:
    """The child: serve UPSTREAM's frames `--latency` s after their stamps, print the port, and
    run until stdin closes (the parent stopped, or is gone)."""
    parser = argparse.ArgumentParser(description="An IP Webcam of constant latency")
    parser.add_argument("upstream", help="base URL of a camera that stamps its frames")
    parser.add_argument("--latency", type=float, required=True, help="seconds after capture")
    parser.add_argument("--stamps", action="store_true", help="send X-Timestamp as well")
    parser.add_argument("--fps", type=float, default=15.0, help="for /status.json")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent stops it
    _run_first()

    async def serve() -> None:
        capture = RelayedCapture(args.upstream, args.latency)
        sim = IpWebcamSim.relayed(capture, args.fps, StreamStyle(stamps=args.stamps))
        await sim.start()
        print(f"listening on {sim.port}", flush=True)
        sys.stdout = sys.stderr  # nobody reads the pipe any more: a later print must not fill it
        loop = asyncio.get_running_loop()
        try:
            await loop.run_in_executor(None, sys.stdin.buffer.read)  # until EOF
        finally:
            await sim.stop()

    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(serve())
    return 0


__all__ = ["RelayedCamera", "RelayedCapture"]

if __name__ == "__main__":
    raise SystemExit(main())
