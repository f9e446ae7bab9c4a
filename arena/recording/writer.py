"""Rotating MCAP files written by a thread of their own, fed by a bounded queue that never blocks.

The event loop only enqueues frozen values; turning them into JSON and writing them happens in the
writer thread. A full queue drops the newest message and counts it, so a slow disk costs gaps in a
recording, never a stalled arena; camera frames are also bounded by their bytes waiting
(`queue_bytes`). A latched message (the game's world, the kiosk's boards, a robot camera's
intrinsics: state rather than news) is written again at the start of every later file, so each
file replays on its own. The chunk in progress is flushed every `flush_s`, so a server
killed mid-file leaves a file that reads up to its last flushed chunk.
"""

from __future__ import annotations

import contextlib
import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from mcap.writer import CompressionType, Writer

from arena.recording.schemas import Channel

_LOGGER = logging.getLogger(__name__)

SUFFIX = ".mcap"
_STOP = object()


@dataclass(frozen=True)
class RecordingLimits:
    """When a file is rotated, what is kept on disk, how often a chunk is made readable."""

    max_file_bytes: int = 256 * 2**20
    max_file_s: float = 30 * 60.0
    max_total_bytes: int = 2 * 2**30
    max_age_s: float = 14 * 86400.0
    flush_s: float = 1.0
    queue_size: int = 20_000
    queue_bytes: int = 64 * 2**20  # of camera frames (the `size` given to `put`) waiting at most


@dataclass(frozen=True)
class RecordingFile:
    """A recording on disk."""

    name: str
    size: int
    modified: float  # wall clock, s since the epoch


def list_recordings(directory: Path) -> list[RecordingFile]:
    """The recordings in `directory`, oldest first (a missing directory has none)."""
    files = []
    try:
        entries = list(directory.iterdir())
    except FileNotFoundError:
        return []
    for path in entries:
        if path.suffix != SUFFIX or not path.is_file() or path.is_symlink():
            continue
        stat = path.stat()
        files.append(RecordingFile(path.name, stat.st_size, stat.st_mtime))
    return sorted(files, key=lambda f: (f.modified, f.name))


def prune(directory: Path, limits: RecordingLimits, keep: str | None, now: float) -> list[str]:
    """Delete the oldest recordings past the age limit or the total size; never `keep`."""
    files = list_recordings(directory)
    total = sum(f.size for f in files)
    removed = []
    for f in files:
        if f.name == keep:
            continue
        if now - f.modified <= limits.max_age_s and total <= limits.max_total_bytes:
            continue
        with contextlib.suppress(FileNotFoundError):
            (directory / f.name).unlink()
        total -= f.size
        removed.append(f.name)
    return removed


Encoder = Callable[[Any], Any]


@dataclass(frozen=True, slots=True)
class _Queued:
    """A message waiting for the writer thread (what `put` was given)."""

    channel: Channel
    log_time_ns: int
    encode: Encoder
    value: Any
    size: int
    latch: str | None


class _OpenFile:
    def __init__(self, path: Path, started: float) -> None:
        self.path = path
        self.started = started
        self.stream: IO[bytes] = path.open("xb")
        # LZ4: about a tenth of zstd's CPU per chunk; the pose and game JSON compresses well enough.
        self.writer = Writer(self.stream, chunk_size=512 * 1024, compression=CompressionType.LZ4)
        self.writer.start(profile="", library="arena")
        self.channels: dict[str, int] = {}
        self.schemas: dict[str, int] = {}
        self.sequence = 0
        self.unflushed = 0  # message bytes in the chunk in progress (counted uncompressed)

    def channel_id(self, channel: Channel) -> int:
        found = self.channels.get(channel.topic)
        if found is not None:
            return found
        schema_id = self.schemas.get(channel.schema_name)
        if schema_id is None:
            schema_id = self.writer.register_schema(
                channel.schema_name, "jsonschema", channel.schema_bytes()
            )
            self.schemas[channel.schema_name] = schema_id
        found = self.writer.register_channel(channel.topic, "json", schema_id)
        self.channels[channel.topic] = found
        return found

    def size(self) -> int:
        return self.stream.tell() + self.unflushed

    def flush(self) -> None:
        self.writer.flush()
        self.unflushed = 0

    def finish(self) -> None:
        try:
            self.writer.finish()
        finally:
            self.stream.close()


class RecordingWriter:
    """One recording at a time in `directory`, rotated and pruned by `limits`."""

    def __init__(
        self,
        directory: Path,
        limits: RecordingLimits,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.directory = directory
        self.limits = limits
        self._wall_clock = wall_clock
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=limits.queue_size)
        self._thread: threading.Thread | None = None
        self._file: _OpenFile | None = None
        self._queued_bytes = 0
        self._bytes_lock = threading.Lock()
        self._latched: dict[tuple[str, str], tuple[Channel, bytes]] = {}  # writer thread only
        self.written = 0
        self.dropped = 0
        self.dropped_frames = 0  # of the dropped: camera frames, past `queue_bytes`
        self.failed = 0
        self.files_started = 0
        self.flushes = 0  # chunks made readable on disk (what a killed server leaves)

    @property
    def current(self) -> str | None:
        """The name of the file being written, if one is open."""
        open_file = self._file
        return None if open_file is None else open_file.path.name

    def start(self) -> None:
        """Make the folder, prune it, start the writer thread (blocking: call off the loop)."""
        self.directory.mkdir(parents=True, exist_ok=True)
        prune(self.directory, self.limits, None, self._wall_clock())
        self._thread = threading.Thread(target=self._run, name="recording-writer", daemon=True)
        self._thread.start()

    def put(
        self,
        channel: Channel,
        log_time_ns: int,
        encode: Encoder,
        value: Any,
        size: int = 0,
        latch: str | None = None,
    ) -> None:
        """Queue one message (called on the event loop: never blocks). `size`: the bytes it holds
        (a camera frame's), bounded by `queue_bytes`; `latch`: a key under which the newest
        message of `channel` is written again at the start of each new file."""
        if size:
            with self._bytes_lock:
                if self._queued_bytes + size > self.limits.queue_bytes:
                    self.dropped += 1
                    self.dropped_frames += 1
                    return
                self._queued_bytes += size
        try:
            self._queue.put_nowait(_Queued(channel, log_time_ns, encode, value, size, latch))
        except queue.Full:
            self.dropped += 1
            self._release(size)

    def _release(self, size: int) -> None:
        if size:
            with self._bytes_lock:
                self._queued_bytes -= size

    def stop(self) -> None:
        """Write what is queued, finish the file (its summary) and end the thread (blocking)."""
        if self._thread is None:
            return
        self._queue.put(_STOP)
        self._thread.join()
        self._thread = None

    def _run(self) -> None:
        next_flush = time.monotonic() + self.limits.flush_s
        while True:
            timeout = max(0.0, next_flush - time.monotonic())
            try:
                item = self._queue.get(timeout=timeout)
            except queue.Empty:
                item = None
            if item is _STOP:
                self._close()
                return
            if item is not None:
                self._write(item)
            if time.monotonic() >= next_flush:
                next_flush = time.monotonic() + self.limits.flush_s
                self._flush()

    def _write(self, item: _Queued) -> None:
        channel, log_time_ns, latch = item.channel, item.log_time_ns, item.latch
        try:
            data = json.dumps(
                item.encode(item.value), separators=(",", ":"), allow_nan=False
            ).encode()
        except (TypeError, ValueError):
            self.failed += 1
            _LOGGER.exception("recording: cannot encode a message for %s", channel.topic)
            return
        finally:
            self._release(item.size)
        if latch is not None and self._file is None:
            # State alone opens no file: it begins the next one, when something happens.
            self._latched[(channel.topic, latch)] = (channel, data)
            return
        try:
            open_file = self._file_for(len(data), log_time_ns)
            self._add(open_file, channel, log_time_ns, data)
            if latch is not None:
                self._latched[(channel.topic, latch)] = (channel, data)
        except OSError as err:
            # A full or failing disk: lose this message, close the file, try a new one later.
            self.failed += 1
            _LOGGER.warning("recording: cannot write to %s: %s", self.directory, err)
            self._abandon()

    def _add(self, open_file: _OpenFile, channel: Channel, log_time_ns: int, data: bytes) -> None:
        open_file.writer.add_message(
            open_file.channel_id(channel),
            log_time=log_time_ns,
            data=data,
            publish_time=log_time_ns,
            sequence=open_file.sequence,
        )
        open_file.sequence += 1
        open_file.unflushed += len(data)
        self.written += 1

    def _file_for(self, incoming: int, log_time_ns: int) -> _OpenFile:
        now = self._wall_clock()
        open_file = self._file
        if open_file is not None and (
            open_file.size() + incoming > self.limits.max_file_bytes
            or now - open_file.started >= self.limits.max_file_s
        ):
            self._close()
            open_file = None
        if open_file is None:
            open_file = self._file = _OpenFile(self._new_path(now), now)
            self.files_started += 1
            _LOGGER.info("recording to %s", open_file.path)
            prune(self.directory, self.limits, open_file.path.name, now)
            # The state so far, first in the new file, at the time of its first message.
            for channel, data in self._latched.values():
                self._add(open_file, channel, log_time_ns, data)
        return open_file

    def _new_path(self, now: float) -> Path:
        stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(now))
        for n in range(1000):
            name = f"arena-{stamp}{'' if n == 0 else f'-{n}'}{SUFFIX}"
            path = self.directory / name
            if not path.exists():
                return path
        raise OSError(f"no free recording name for {stamp} in {self.directory}")

    def _flush(self) -> None:
        if self._file is None:
            return
        try:
            self._file.flush()
            self.flushes += 1
        except OSError as err:
            _LOGGER.warning("recording: cannot flush %s: %s", self._file.path, err)
            self._abandon()

    def _close(self) -> None:
        open_file, self._file = self._file, None
        if open_file is None:
            return
        try:
            open_file.finish()
            _LOGGER.info("recording %s finished", open_file.path.name)
        except OSError as err:
            _LOGGER.warning("recording: cannot finish %s: %s", open_file.path, err)
        prune(self.directory, self.limits, None, self._wall_clock())

    def _abandon(self) -> None:
        open_file, self._file = self._file, None
        if open_file is not None:
            with contextlib.suppress(OSError):
                open_file.stream.close()
