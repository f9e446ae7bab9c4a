"""A real aiohttp server speaking the Android "IP Webcam" protocol.

/video (MJPEG), /shot.jpg and /photo.jpg, /status.json (`?show_avail=1`), /sensors.json,
/settings/<key>?set=<value>, /settings/ptz?zoom=<n>, /focus, /nofocus, /enabletorch and
/disabletorch, answered the way the phone app answers them ("Ok"), so that clients written for
the app (pydroid-ipcam, Home Assistant's integration) work against it.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

from aiohttp import web

from arena.sim.ipwebcam.capture import Capture, LiveCapture
from arena.sim.ipwebcam.status import SettingError, WebcamSettings
from arena.vision.mjpeg import jpeg_size

BOUNDARY = "Ba4oTvQMY8ew04N8dcnM"  # what the app sends; parsers must not depend on it


@dataclass(frozen=True, slots=True)
class StreamStyle:
    """How the multipart stream is framed, to exercise every parser path."""

    content_length: bool = True
    dashes: bool = True  # "--boundary" lines as RFC 2046 says; False: bare "boundary"
    chunk_bytes: int = 0  # write each part in chunks of this size (0: one write)
    stamps: bool = True  # X-Timestamp on parts and shots (the phone app itself sends none)


class IpWebcamSim:
    """Serves JPEG frames at a fixed rate to any number of clients.

    `frames` may be a list of JPEGs (looped) or a callable `frame(index) -> bytes`, each /video
    client getting every frame in turn; `IpWebcamSim.live(produce)` instead shares one capture of
    a live producer between all clients, as a phone does (see arena.sim.ipwebcam.capture).
    `drop_after` closes each /video connection after that many frames (a flaky Wi-Fi camera);
    `pause()` stops sending frames on every open /video connection without closing any (a phone
    whose camera froze), `resume()` sends again.
    `on_frame(index, monotonic_time)` is called with each frame's capture time: for sequences
    just before it is written, for a live capture when it is produced. Every frame carries that
    time (time.monotonic seconds) as an `X-Timestamp` header, on its part of /video and on a shot
    (unless `style.stamps` is off, as from the real app).
    """

    def __init__(
        self,
        frames: Sequence[bytes] | Callable[[int], bytes],
        fps: float = 30.0,
        style: StreamStyle | None = None,
        drop_after: int | None = None,
        on_frame: Callable[[int, float], None] | None = None,
    ) -> None:
        """Create the server (not listening yet)."""
        if fps <= 0:
            raise ValueError(f"fps must be positive, not {fps}")
        self._frame = frames if callable(frames) else (lambda i: frames[i % len(frames)])
        self.fps = fps
        self.style = style or StreamStyle()
        self.drop_after = drop_after
        self._on_frame = on_frame
        self._runner: web.AppRunner | None = None
        self._epoch = time.monotonic()
        self._capture: Capture | None = None
        self._settings: WebcamSettings | None = None
        self._sending = asyncio.Event()
        self._sending.set()
        self.connections = 0  # /video connections ever made
        self.watching = 0  # /video connections open now
        self.frames_sent = 0
        self.frames_skipped = 0  # sequence frames missed while a /video writer was stalled
        self.port = 0

    @classmethod
    def live(
        cls,
        produce: Callable[[float], bytes],
        fps: float = 15.0,
        latency_s: float = 0.0,
        style: StreamStyle | None = None,
        drop_after: int | None = None,
        on_frame: Callable[[int, float], None] | None = None,
    ) -> IpWebcamSim:
        """A camera whose frames `produce(t)` renders from the live world at capture time t,
        captured only while someone watches and published `latency_s` after t."""
        sim = cls(lambda index: produce(time.monotonic()), fps, style, drop_after)
        sim._capture = LiveCapture(produce, fps, latency_s, on_frame)
        return sim

    @classmethod
    def relayed(
        cls, capture: Capture, fps: float = 15.0, style: StreamStyle | None = None
    ) -> IpWebcamSim:
        """A camera that serves `capture`'s frames (arena.sim.ipwebcam.relayed)."""
        sim = cls(_no_sequence, fps, style)
        sim._capture = capture
        return sim

    @property
    def capture(self) -> Capture | None:
        """The shared live capture, or None for a sequence of frames."""
        return self._capture

    @property
    def url(self) -> str:
        """Base URL, e.g. http://127.0.0.1:41234 (append /video or /shot.jpg)."""
        return f"http://127.0.0.1:{self.port}"

    def pause(self) -> None:
        """Stop sending /video frames; the connections stay open and silent."""
        self._sending.clear()

    def resume(self) -> None:
        """Send /video frames again (of now: the ones missed are gone)."""
        self._sending.set()

    def current_index(self) -> int:
        """Index of the frame the "camera" shows now (frames advance with wall time)."""
        return int((time.monotonic() - self._epoch) * self.fps)

    async def start(self, port: int = 0) -> str:
        """Listen on 127.0.0.1 (`port` 0 picks a free one); return the base URL."""
        app = web.Application()
        app.router.add_get("/video", self._video)
        app.router.add_get("/shot.jpg", self._shot)
        app.router.add_get("/photo.jpg", self._shot)
        app.router.add_get("/status.json", self._status)
        app.router.add_get("/sensors.json", self._sensors)
        app.router.add_get("/settings/{key}", self._setting)
        for path, key, value in (
            ("/focus", "focusmode", "auto"),
            ("/nofocus", "focusmode", "off"),
            ("/enabletorch", "torch", "on"),
            ("/disabletorch", "torch", "off"),
        ):
            app.router.add_get(path, self._toggle(key, value))
        self._runner = web.AppRunner(app, handle_signals=False, shutdown_timeout=0.5)
        await self._runner.setup()
        site = web.TCPSite(self._runner, "127.0.0.1", port)
        await site.start()
        self.port = site._server.sockets[0].getsockname()[1]  # type: ignore[union-attr]
        return self.url

    async def __aenter__(self) -> IpWebcamSim:
        """Start listening on a free port."""
        await self.start()
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        """Stop."""
        await self.stop()

    async def stop(self) -> None:
        """Close every connection and stop listening (the capture first: a relayed one ends
        its viewers, which would otherwise wait for its next frame)."""
        if self._capture is not None:
            await self._capture.stop()
        if self._runner is not None:
            await self._runner.cleanup()
            self._runner = None

    async def _current_jpeg(self) -> tuple[bytes, float]:
        """The frame the camera shows now and its capture time."""
        if self._capture is not None:
            frame = await self._capture.snapshot()
            return frame.data, frame.t
        t = time.monotonic()
        return await asyncio.to_thread(self._frame, self.current_index()), t

    async def _shot(self, request: web.Request) -> web.Response:
        """One JPEG of the current frame, stamped."""
        data, t = await self._current_jpeg()
        headers = {"X-Timestamp": _stamp(t)} if self.style.stamps else {}
        return web.Response(body=data, content_type="image/jpeg", headers=headers)

    async def settings(self) -> WebcamSettings:
        """The app's settings, at the size of the frames served (known from the first one)."""
        if self._settings is None:
            size = jpeg_size((await self._current_jpeg())[0]) or (0, 0)
            self._settings = WebcamSettings(*size, fps=self.fps)
        return self._settings

    async def _status(self, request: web.Request) -> web.Response:
        """/status.json as the app writes it; `show_avail=1` adds every setting's choices."""
        settings = await self.settings()
        avail = request.query.get("show_avail") == "1"
        return web.json_response(settings.status(self.watching, show_avail=avail))

    async def _sensors(self, request: web.Request) -> web.Response:
        """/sensors.json: this phone has no sensors to report."""
        return web.json_response({})

    async def _setting(self, request: web.Request) -> web.Response:
        """/settings/<key>?set=<value> (and /settings/ptz?zoom=<n>): "Ok", or 400 with why not."""
        key = request.match_info["key"]
        if key == "ptz":
            key, value = "zoom", request.query.get("zoom")
        else:
            value = request.query.get("set")
        if value is None:
            return web.Response(status=400, text="missing value (?set=...)")
        try:
            (await self.settings()).change(key, value)
        except SettingError as err:
            return web.Response(status=400, text=str(err))
        return web.Response(text="Ok")

    def _toggle(self, key: str, value: str) -> Callable[[web.Request], Awaitable[web.Response]]:
        """A handler for one of the app's fixed switches (/focus, /enabletorch, ...)."""

        async def handler(request: web.Request) -> web.Response:
            """Set the switch and answer like the app."""
            (await self.settings()).change(key, value)
            return web.Response(text="Ok")

        return handler

    async def _video(self, request: web.Request) -> web.StreamResponse:
        """The endless multipart/x-mixed-replace stream."""
        self.connections += 1
        self.watching += 1
        try:
            response = web.StreamResponse()
            response.content_type = "multipart/x-mixed-replace"
            response.headers["Content-Type"] = f"multipart/x-mixed-replace;boundary={BOUNDARY}"
            response.headers["Cache-Control"] = "no-cache"
            await response.prepare(request)
            delimiter = (f"--{BOUNDARY}" if self.style.dashes else BOUNDARY).encode()
            if self._capture is not None:
                await self._stream_live(response, delimiter, self._capture)
            else:
                await self._stream_sequence(response, delimiter)
        except ConnectionResetError:
            return response  # the client went away
        finally:
            self.watching -= 1
        # Dropping mid-stream: close the transport without a clean end of the response.
        if request.transport is not None:
            request.transport.close()
        return response

    async def _stream_live(
        self, response: web.StreamResponse, delimiter: bytes, capture: Capture
    ) -> None:
        """Write the shared capture's frames as they come (the latest when behind)."""
        sent = 0
        async with contextlib.aclosing(capture.frames()) as frames:
            async for frame in frames:
                if not self._sending.is_set():
                    await self._sending.wait()
                    continue  # the frame taken before the pause is old now
                await self._write_part(response, delimiter, frame.data, frame.t)
                self.frames_sent += 1
                sent += 1
                if self.drop_after is not None and sent >= self.drop_after:
                    return

    async def _stream_sequence(self, response: web.StreamResponse, delimiter: bytes) -> None:
        """Write every frame of the sequence in turn at the frame rate."""
        index = self.current_index()
        next_due = time.monotonic()
        sent = 0
        while self.drop_after is None or sent < self.drop_after:
            if not self._sending.is_set():
                await self._sending.wait()
                index, next_due = self.current_index(), time.monotonic()
            data = await asyncio.to_thread(self._frame, index)
            now = time.monotonic()
            if self._on_frame is not None:
                self._on_frame(index, now)
            await self._write_part(response, delimiter, data, now)
            self.frames_sent += 1
            sent += 1
            index += 1
            next_due += 1.0 / self.fps
            behind = int((time.monotonic() - next_due) * self.fps)
            if behind > 0:
                # A phone that stalled does not catch up: the frames it missed are gone, the
                # next one is of now (a burst of old frames would not be a camera).
                index += behind
                next_due += behind / self.fps
                self.frames_skipped += behind
            await asyncio.sleep(max(0.0, next_due - time.monotonic()))

    async def _write_part(
        self, response: web.StreamResponse, delimiter: bytes, data: bytes, t: float
    ) -> None:
        """Write one multipart part, stamped with its capture time, in the configured framing."""
        head = delimiter + b"\r\nContent-Type: image/jpeg\r\n"
        if self.style.stamps:
            head += f"X-Timestamp: {_stamp(t)}\r\n".encode()
        if self.style.content_length:
            head += f"Content-Length: {len(data)}\r\n".encode()
        part = head + b"\r\n" + data + b"\r\n"
        step = self.style.chunk_bytes
        if step <= 0:
            await response.write(part)
            return
        for i in range(0, len(part), step):
            await response.write(part[i : i + step])


def _no_sequence(index: int) -> bytes:
    """The frame sequence of a camera that serves a capture (never read)."""
    raise LookupError("this camera serves a capture, not a sequence")


def _stamp(t: float) -> str:
    """A capture time as an `X-Timestamp` value: seconds with microseconds, as mjpg-streamer's."""
    return f"{t:.6f}"


def main(argv: list[str] | None = None) -> int:
    """`python -m arena.sim.ipwebcam.server FOLDER`: serve a folder's JPEGs like the phone app does."""
    import argparse
    from pathlib import Path

    parser = argparse.ArgumentParser(description="Serve JPEG frames as an IP Webcam on 127.0.0.1")
    parser.add_argument("folder", type=Path, help="folder of .jpg frames, served in name order")
    parser.add_argument("--fps", type=float, default=30.0)
    parser.add_argument("--port", type=int, default=8080)
    args = parser.parse_args(argv)
    paths = sorted(args.folder.glob("*.jpg")) if args.folder.is_dir() else []
    if not paths:
        parser.exit(2, f"{args.folder}: no .jpg frames\n")
    if not args.fps > 0:
        parser.exit(2, f"--fps must be positive, not {args.fps}\n")
    frames = [p.read_bytes() for p in paths]

    async def serve() -> None:
        """Serve the frames until cancelled, then stop the server."""
        sim = IpWebcamSim(frames, fps=args.fps)
        url = await sim.start(args.port)
        print(f"serving {len(frames)} frames at {url}/video (also /shot.jpg)", flush=True)
        try:
            await asyncio.Event().wait()
        finally:
            await sim.stop()

    with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C is how one stops it
        asyncio.run(serve())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
