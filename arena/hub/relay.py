"""The pose-stamped video relay: each robot's own camera, pulled once, to every viewer of it.

A robot's `camera` (an IP Webcam MJPEG URL) is read only while someone watches it: the first
`watch` starts the pull, the last unwatch stops it. Each JPEG goes to the viewers untouched as
the binary Socket.IO event `frame` (header, bytes), the header stamped with the robot's tracked
pose at the frame's capture time (the camera's own stamp, else arrival minus `camera_latency_s`):
interpolated between the track at the overhead frames captured around it (FRAME_POSES), so a frame
waits, at most `pose_wait_s` and never past the next frame, for the overhead camera to have seen
the robot at or after its capture time; without that, carried on along the tracked POSES.
A viewer has at most one frame in flight: the next one waits for its ack (or `ack_timeout_s`),
and a viewer with packets still queued on the server is skipped, so a slow browser only lowers
its own frame rate and nothing queues for it. Camera news goes to the viewers as `video {robot, status, reason, hint}` (`hint`: the reason in
plain words for a player, "" when there is none).
"""

from __future__ import annotations

import asyncio
import collections
import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

import socketio

from arena.bus import Unsubscribe
from arena.config import RobotConfig
from arena.config.calibration import CalibrationError
from arena.hub.camera_info import camera_info
from arena.hub.engineio_compat import backlog, emit_acked, emit_now
from arena.model.pose_history import PoseHistories, frame_pose
from arena.model.types import JpegFrame, Pose2D, RobotPose
from arena.tasks import stop_tasks
from arena.vision.camera_model import CameraModel
from arena.vision.frames import Frame, FrameSource
from arena.vision.mjpeg import jpeg_size
from arena.vision.sources_http import MjpegSource
from arena.vision.status import STALL_AFTER_S

_LOGGER = logging.getLogger(__name__)

FRAME_EVENT = "frame"  # (header, JPEG bytes), acked by the viewer
CAMERA_EVENT = "camera_info"  # arena.hub.camera_info for the stream's size, before its frames
VIDEO_EVENT = "video"  # {robot, status, reason, hint}
ACK_TIMEOUT_S = 0.5  # a frame not acked by then no longer holds back the next one
MAX_ACK_TIMEOUT_S = 4.0  # the timeout doubles per miss up to this (a viewer that stopped acking)
MAX_QUEUED_PACKETS = 4  # a viewer with more engine.io packets waiting than this is skipped
MAX_FRAME_BYTES = 4 * 1024 * 1024  # larger parts are not camera frames; dropped
# How long a frame may wait for the overhead camera's pose at its capture time: an overhead
# frame is located some 30 ms after its capture, a robot's camera frame arrives 50-100 ms after
# its own, so the wait is rare and short unless the overhead camera lags (or lost the robot).
POSE_WAIT_S = 0.1
UNSEEN_AFTER_S = 0.3  # a robot the overhead camera has not seen for longer is not waited for


class StreamStatus(StrEnum):
    """A robot camera's state as its viewers are told it (`video`): the source's, or the relay's
    own before and without one."""

    IDLE = "idle"  # nobody watches: nothing is pulled
    CONNECTING = "connecting"
    STREAMING = "streaming"
    OFFLINE = "offline"
    ENDED = "ended"
    NO_CAMERA = "no camera"  # the robot has no `camera` URL
    STALLED = "stalled"  # streaming, but no frame for STALL_AFTER_S (until frames come or it drops)


@dataclass(eq=False)
class _Viewer:
    """One (namespace, sid) watching one robot."""

    sid: str
    namespace: str
    in_flight: int = 0  # seq of the unacknowledged frame, 0 when free
    timer: asyncio.TimerHandle | None = None
    misses: int = 0  # ack timeouts in a row
    sent_seq: int = 0
    size: tuple[int, int] | None = None  # the size of the camera_info this viewer was sent
    sent: int = 0
    skipped: int = 0


@dataclass(eq=False, slots=True)
class _Waiting:
    """A frame that came before the overhead camera's pose at its capture time."""

    data: bytes
    size: tuple[int, int]
    captured: float
    arrival: float
    timer: asyncio.TimerHandle


@dataclass(eq=False)
class _Stream:
    """One robot's camera: its viewers, its latest frame and the task pulling it."""

    robot: RobotConfig
    viewers: dict[tuple[str, str], _Viewer] = field(default_factory=dict)
    task: asyncio.Task[None] | None = None
    source: FrameSource | None = None
    header: dict[str, Any] | None = None
    data: bytes = b""
    arrival: float = 0.0
    received_at: float = 0.0  # when the newest frame came (the relay's clock)
    seq: int = 0
    waiting: _Waiting | None = None
    status: StreamStatus = StreamStatus.IDLE
    reason: str = ""
    hint: str = ""
    pulls: int = 0  # how often the pull was started
    frames: int = 0
    bad_frames: int = 0
    waited: int = 0  # frames that waited for their pose
    waited_out: int = 0  # of those, sent when the wait ran out (with the tracked pose)

    def set_status(self, status: StreamStatus, reason: str = "", hint: str = "") -> None:
        """The camera's state as its viewers are told it (`video`): a new status replaces all
        three, so no reason or hint outlives the state it was for."""
        self.status, self.reason, self.hint = status, reason, hint


class VideoRelay:
    """Relays each robot's camera to its viewers; feed it POSES with `add_pose`."""

    def __init__(
        self,
        sio: socketio.AsyncServer,
        robots: Iterable[RobotConfig],
        source_factory: Callable[[str], FrameSource] = MjpegSource,
        ack_timeout_s: float = ACK_TIMEOUT_S,
        clock: Callable[[], float] = time.monotonic,
        pose_wait_s: float = POSE_WAIT_S,
        on_frame: Callable[[JpegFrame], None] | None = None,
    ) -> None:
        """Viewers are reached through `sio`; `source_factory(url)` opens a camera (and stamps
        its frames' arrival with `clock`, the clock of the poses); a frame waits up to
        `pose_wait_s` for the overhead camera's pose at its capture time (0: never);
        `on_frame` gets every good frame as it is stamped (the recording)."""
        self._sio = sio
        self._streams = {robot.name: _Stream(robot) for robot in robots}
        self._models = {name: _model(s.robot) for name, s in self._streams.items()}
        self._open = source_factory
        self._ack_timeout = ack_timeout_s
        self._clock = clock
        self._poses = PoseHistories()  # POSES: the track carried on to its newest input
        self._measured = PoseHistories()  # FRAME_POSES: the track at overhead capture times
        self._pose_wait = pose_wait_s
        self._on_frame = on_frame
        self._frame_sizes: dict[str, tuple[int, int]] = {}  # robot -> size `on_frame` was told
        self._background: set[asyncio.Future[Any]] = set()  # status emits, pulls being cancelled
        # Arrival (parsed off the camera stream) to handed to engine.io, in ms: frames sent as
        # they arrived, and frames that waited for their viewer's ack of the one before.
        self.send_delays_ms: collections.deque[float] = collections.deque(maxlen=8192)
        self.held_delays_ms: collections.deque[float] = collections.deque(maxlen=8192)

    def add_pose(self, pose: RobotPose) -> None:
        """Remember a tracked pose (the POSES bus callback); stale repeats are not new poses."""
        p = pose.pose
        if pose.stale or pose.robot not in self._streams:
            return
        if math.isfinite(pose.t) and math.isfinite(p.x + p.y + p.yaw):
            self._poses.add(pose.robot, pose.t, p)

    def add_frame_pose(self, pose: RobotPose) -> None:
        """Remember the track at an overhead frame's capture time (the FRAME_POSES callback);
        a frame waiting for it goes out."""
        p = pose.pose
        stream = self._streams.get(pose.robot)
        if stream is None or not (math.isfinite(pose.t) and math.isfinite(p.x + p.y + p.yaw)):
            return
        self._measured.add(pose.robot, pose.t, p)
        if stream.waiting is not None and pose.t >= stream.waiting.captured:
            self._stamp_waiting(stream)

    def pose_at(self, robot: str, t: float) -> dict[str, float] | None:
        """The pose a frame of `robot` captured at t is stamped with (`frame`'s `pose`)."""
        history = self._measured.history(robot)
        pose = frame_pose(history, self._poses.history(robot), t)
        return None if pose is None else {"x": pose.x, "y": pose.y, "yaw": pose.yaw}

    def camera_info(self, robot: str, width: int, height: int) -> dict[str, Any]:
        """What a viewer needs to draw over `robot`'s video at width x height (arena.hub.camera_info)."""
        return camera_info(self._stream(robot).robot, self._models[robot], width, height)

    def watch(self, robot: str, sid: str, namespace: str) -> Unsubscribe:
        """Send `robot`'s video to one client until the returned function is called.

        Raises ValueError for a robot that is not configured. A robot without a camera gets
        `video {status: "no camera"}` and nothing else.
        """
        stream = self._stream(robot)
        key = (namespace, sid)
        viewer = stream.viewers.get(key)
        if viewer is None:
            viewer = stream.viewers[key] = _Viewer(sid, namespace)
        if stream.robot.camera is None:
            stream.set_status(StreamStatus.NO_CAMERA, f"robot {robot} has no camera")
        elif stream.task is None:
            stream.pulls += 1
            stream.set_status(StreamStatus.CONNECTING)
            stream.task = asyncio.create_task(self._pull(stream), name=f"video {robot}")
        self._tell(stream, viewer)

        def unwatch() -> None:
            """Stop this client's video; the last viewer leaving stops the pull."""
            if stream.viewers.get(key) is not viewer:
                return
            del stream.viewers[key]
            if viewer.timer is not None:
                viewer.timer.cancel()
            if not stream.viewers and stream.task is not None:
                stream.task.cancel()
                self._hold(stream.task)
                stream.task = None
                stream.set_status(StreamStatus.IDLE)

        return unwatch

    def stats(self) -> dict[str, dict[str, Any]]:
        """Per robot: viewers, whether it is pulled, pulls started, frames, bad frames, status."""
        return {
            name: {
                "viewers": len(s.viewers),
                "pulling": s.task is not None,
                "pulls": s.pulls,
                "frames": s.frames,
                "bad_frames": s.bad_frames,
                "waited": s.waited,
                "waited_out": s.waited_out,
                "status": s.status,
                "reason": s.reason,
                "sent": sum(v.sent for v in s.viewers.values()),
                "skipped": sum(v.skipped for v in s.viewers.values()),
            }
            for name, s in self._streams.items()
        }

    async def stop(self) -> None:
        """Stop every pull (viewers are left to their namespaces)."""
        for stream in self._streams.values():
            for viewer in stream.viewers.values():
                if viewer.timer is not None:
                    viewer.timer.cancel()
            stream.viewers.clear()
            if stream.task is not None:
                stream.task.cancel()
                self._hold(stream.task)
                stream.task = None
        await stop_tasks(*self._background)

    def _stream(self, robot: str) -> _Stream:
        stream = self._streams.get(robot)
        if stream is None:
            raise ValueError(f"no robot named {robot[:64]!r}")
        return stream

    async def _pull(self, stream: _Stream) -> None:
        """Read the camera while watched (the source reconnects itself), relaying every frame."""
        assert stream.robot.camera is not None
        source = stream.source = self._open(stream.robot.camera)
        source.on_status = lambda src: self._on_status(stream, src)
        watchdog = asyncio.create_task(self._watch_stall(stream), name=f"stall {stream.robot.name}")
        self._hold(watchdog)
        try:
            async for frame in source.frames():
                stream.received_at = self._clock()
                if stream.status == StreamStatus.STALLED:
                    stream.set_status(StreamStatus.STREAMING)  # frames again
                    self._tell_all(stream)
                if self._take(stream, frame):
                    await self._send_free(stream)
        except asyncio.CancelledError:
            raise
        except Exception as err:  # a source bug must not take the server down; viewers are told
            _LOGGER.exception("video of %s failed", stream.robot.name)
            stream.set_status(
                StreamStatus.OFFLINE,
                f"relay error: {err}",
                "the server's video relay failed; the operator has been told",
            )
            self._tell_all(stream)
        finally:
            source.on_status = None
            watchdog.cancel()
            if stream.waiting is not None:
                stream.waiting.timer.cancel()
                stream.waiting = None

    async def _watch_stall(self, stream: _Stream) -> None:
        """Say `stalled` when a streaming camera has sent nothing for more than STALL_AFTER_S
        (its stream open and silent), checked a few times within that."""
        while True:
            await asyncio.sleep(STALL_AFTER_S / 4)
            silent = self._clock() - stream.received_at
            if stream.status == StreamStatus.STREAMING and silent > STALL_AFTER_S:
                stream.set_status(
                    StreamStatus.STALLED,
                    f"no frame for more than {STALL_AFTER_S:g} s",
                    "the phone stopped sending video (Wi-Fi or battery?)",
                )
                self._tell_all(stream)

    def _take(self, stream: _Stream, frame: Frame) -> bool:
        """Make `frame` the stream's latest, stamped, or the one waiting for its pose; True when
        a newly stamped frame is ready to send, False for a bad part or a frame that waits.

        A frame that waits is stamped when the track reaches its capture time
        (`add_frame_pose`), when its wait runs out, or when the next frame comes, whichever is
        first: it never holds back the frame rate."""
        data = frame.data
        size = jpeg_size(data) if data is not None and len(data) <= MAX_FRAME_BYTES else None
        if data is None or size is None:
            stream.bad_frames += 1
            return False
        robot = stream.robot
        captured = frame.t if frame.stamped else frame.t - robot.camera_latency_s
        ready = stream.waiting is not None  # the one waiting goes out now, whatever is known
        if ready:
            self._stamp_waiting(stream, out_of_time=True, send=False)
        measured = self._measured.history(robot.name)
        newest = None if measured is None else measured.newest()
        # Nothing to wait for once known, nor when the overhead camera has not seen the robot
        # for a while (it is hidden, or its track was lost).
        if (
            self._pose_wait <= 0
            or newest is None
            or not 0.0 < captured - newest[0] <= UNSEEN_AFTER_S
        ):
            self._stamp(stream, data, size, captured, frame.t)
            return True
        timer = asyncio.get_running_loop().call_later(
            self._pose_wait, self._stamp_waiting, stream, True
        )
        stream.waiting = _Waiting(data, size, captured, frame.t, timer)
        stream.waited += 1
        return ready

    def _stamp(
        self, stream: _Stream, data: bytes, size: tuple[int, int], captured: float, arrival: float
    ) -> None:
        """Make a frame the stream's latest, its header stamped with the pose at `captured`."""
        stream.seq += 1
        stream.frames += 1
        stream.data, stream.arrival = data, arrival
        stream.header = {
            "robot": stream.robot.name,
            "seq": stream.seq,
            "t": captured,
            "pose": self.pose_at(stream.robot.name, captured),
            "width": size[0],
            "height": size[1],
        }
        if self._on_frame is not None:
            self._record(stream.robot.name, data, size, captured, stream.header["pose"])

    def _record(
        self,
        robot: str,
        data: bytes,
        size: tuple[int, int],
        captured: float,
        pose: dict[str, float] | None,
    ) -> None:
        """Hand a stamped frame to `on_frame`, with the intrinsics on the first of a size."""
        assert self._on_frame is not None
        info = None
        if self._frame_sizes.get(robot) != size:
            self._frame_sizes[robot] = size
            info = self.camera_info(robot, *size)
        stamped = None if pose is None else Pose2D(pose["x"], pose["y"], pose["yaw"])
        self._on_frame(JpegFrame(robot, captured, data, stamped, info))

    def _stamp_waiting(self, stream: _Stream, out_of_time: bool = False, send: bool = True) -> None:
        """Stamp the frame that waits for its pose with what is known now; send it (`send`) to
        the viewers that are free."""
        waiting, stream.waiting = stream.waiting, None
        if waiting is None:
            return
        waiting.timer.cancel()
        stream.waited_out += out_of_time
        self._stamp(stream, waiting.data, waiting.size, waiting.captured, waiting.arrival)
        if send and stream.task is not None:
            self._hold(asyncio.ensure_future(self._send_free(stream)))

    async def _send_free(self, stream: _Stream) -> None:
        """Send the latest frame to every viewer that is free."""
        for viewer in list(stream.viewers.values()):
            if not viewer.in_flight:
                await self._send(stream, viewer)

    async def _send(self, stream: _Stream, viewer: _Viewer, held: bool = False) -> None:
        """Send the latest frame to a free viewer whose queue on the server is (nearly) empty;
        `held`: the frame came while the viewer was busy."""
        header = stream.header
        if header is None or header["seq"] <= viewer.sent_seq:
            return
        if backlog(self._sio, viewer.sid, viewer.namespace) > MAX_QUEUED_PACKETS:
            viewer.skipped += 1  # still writing earlier packets to it: nothing more queues
            return
        seq = header["seq"]
        size = (header["width"], header["height"])
        viewer.in_flight = viewer.sent_seq = seq
        try:
            if viewer.size != size:
                viewer.size = size
                info = self.camera_info(stream.robot.name, *size)
                await emit_now(self._sio, CAMERA_EVENT, info, viewer.namespace, viewer.sid)

            async def acked(*_: Any) -> None:
                """The viewer has the frame: free it and send what came meanwhile."""
                await self._release(stream, viewer, seq)

            # age_s: capture to now, the server's part of the frame's latency (this viewer's).
            stamped = {**header, "age_s": round(self._clock() - header["t"], 4)}
            frame = (stamped, stream.data)
            if not await emit_acked(
                self._sio, FRAME_EVENT, frame, viewer.sid, viewer.namespace, acked
            ):
                viewer.in_flight = 0  # the client went away; its namespace unwatches it
                return
        except Exception:  # the client went away between the check and the send
            _LOGGER.debug("video frame to %s failed", viewer.sid, exc_info=True)
            viewer.in_flight = 0
            return
        viewer.sent += 1
        delays = self.held_delays_ms if held else self.send_delays_ms
        delays.append((self._clock() - stream.arrival) * 1e3)
        delay = min(self._ack_timeout * 2**viewer.misses, MAX_ACK_TIMEOUT_S)
        viewer.timer = asyncio.get_running_loop().call_later(delay, self._expire, viewer, seq)

    def _expire(self, viewer: _Viewer, seq: int) -> None:
        """No ack in time: the next frame to arrive may go (the timeout grows while it lasts)."""
        if viewer.in_flight == seq:
            viewer.in_flight = 0
            viewer.timer = None
            viewer.misses += 1

    async def _release(self, stream: _Stream, viewer: _Viewer, seq: int) -> None:
        """The viewer acknowledged `seq`: it is free again, and gets a newer frame at once."""
        if viewer.in_flight != seq:
            return  # a late ack of a frame that timed out
        viewer.in_flight = 0
        viewer.misses = 0
        if viewer.timer is not None:
            viewer.timer.cancel()
            viewer.timer = None
        if stream.viewers.get((viewer.namespace, viewer.sid)) is viewer:
            await self._send(stream, viewer, held=True)

    def _on_status(self, stream: _Stream, source: FrameSource) -> None:
        """The camera connected or went away: tell its viewers why."""
        stream.set_status(StreamStatus(source.status.value), source.error, source.hint)
        self._tell_all(stream)

    def _tell_all(self, stream: _Stream) -> None:
        for viewer in stream.viewers.values():
            self._tell(stream, viewer)

    def _tell(self, stream: _Stream, viewer: _Viewer) -> None:
        """Send one viewer the stream's status (without waiting: a status is small and rare)."""
        message = {
            "robot": stream.robot.name,
            "status": stream.status,
            "reason": stream.reason,
            "hint": stream.hint,
        }
        self._hold(
            asyncio.ensure_future(
                self._sio.emit(VIDEO_EVENT, message, to=viewer.sid, namespace=viewer.namespace)
            )
        )

    def _hold(self, task: asyncio.Future[Any]) -> None:
        """Keep a reference to a background task until it is done."""
        self._background.add(task)
        task.add_done_callback(self._background.discard)


def _model(robot: RobotConfig) -> CameraModel | None:
    """The robot camera's calibration, read once (arena.toml has checked the file)."""
    if robot.camera_calibration is None:
        return None
    try:
        return CameraModel.load(robot.camera_calibration)
    except CalibrationError as err:
        _LOGGER.warning("robot %s: camera calibration not usable: %s", robot.name, err)
        return None
