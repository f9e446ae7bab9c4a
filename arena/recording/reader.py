"""Reading recordings back: messages in file order, a file cut short read up to its last chunk."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import McapReader, NonSeekingReader, SeekingReader
from mcap.summary import Summary

# No record of ours comes near this; a larger one is a damaged or hostile file, not a reason to
# allocate gigabytes (the library's own default limit is 4 GiB).
MAX_RECORD_BYTES = 64 * 2**20
MAX_MESSAGE_BYTES = 16 * 2**20
MAGIC = b"\x89MCAP0\r\n"


class RecordingError(Exception):
    """A file that is not a readable recording (the message names the file)."""


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """One message as written: its channel's topic, its log time (ns, wall clock), the JSON."""

    topic: str
    log_time_ns: int
    data: Any


@dataclass(frozen=True)
class RecordingInfo:
    """What a recording holds: message counts per topic and the time they span (ns)."""

    messages: int
    start_ns: int
    end_ns: int
    topics: dict[str, int]
    complete: bool  # the summary is there: the file was finished, not cut short


def _summary(stream: Any) -> Summary | None:
    try:
        return SeekingReader(stream, record_size_limit=MAX_RECORD_BYTES).get_summary()
    except (McapError, EOFError, ValueError, OSError):
        return None


def iter_recording(
    path: Path, topics: Iterable[str] | None = None, start_ns: int | None = None
) -> Iterator[RecordedMessage]:
    """Every JSON message of `path` in the order written (at or after `start_ns`); stops quietly
    where a file that was cut short (a server killed mid-file) ends."""
    wanted = None if topics is None else list(topics)
    try:
        stream = path.open("rb")
    except OSError as err:
        raise RecordingError(f"{path}: cannot open: {err.strerror}") from None
    with stream:
        try:
            header = stream.read(len(MAGIC))
            if len(header) < len(MAGIC) and MAGIC.startswith(header):
                return  # nothing reached the disk before the file was cut short
            if header != MAGIC:
                raise RecordingError(f"{path}: not an MCAP file")
            stream.seek(0)
            summary = _summary(stream) if start_ns is not None else None
            stream.seek(0)
            if summary is not None and summary.chunk_indexes:
                # A finished file: its chunk index takes a seek straight to the chunk it needs.
                reader: McapReader = SeekingReader(stream, record_size_limit=MAX_RECORD_BYTES)
                messages = reader.iter_messages(wanted, starting_at=start_ns)
            else:
                reader = NonSeekingReader(stream, record_size_limit=MAX_RECORD_BYTES)
                messages = reader.iter_messages(wanted, log_time_order=False, starting_at=start_ns)
            for _schema, channel, message in messages:
                if channel.message_encoding != "json" or len(message.data) > MAX_MESSAGE_BYTES:
                    continue
                try:
                    data = json.loads(message.data)
                except (UnicodeDecodeError, ValueError, RecursionError):
                    continue
                yield RecordedMessage(channel.topic, message.log_time, data)
        except (McapError, EOFError, ValueError, KeyError) as err:
            # The end of a file that was never finished: everything before it has been read.
            if isinstance(err, McapError) and "expected header" in str(err):
                raise RecordingError(f"{path}: not an MCAP file") from None
            return


def recording_info(path: Path) -> RecordingInfo:
    """Counts and time range of a recording, from its summary or, cut short, by reading it."""
    try:
        with path.open("rb") as stream:
            summary = _summary(stream)
    except OSError as err:
        raise RecordingError(f"{path}: cannot open: {err.strerror}") from None
    if summary is not None and summary.statistics is not None:
        stats = summary.statistics
        topics = {
            summary.channels[cid].topic: count
            for cid, count in stats.channel_message_counts.items()
            if cid in summary.channels
        }
        return RecordingInfo(
            stats.message_count, stats.message_start_time, stats.message_end_time, topics, True
        )
    counts: dict[str, int] = {}
    start = end = 0
    n = 0
    for message in iter_recording(path):
        if n == 0:
            start = message.log_time_ns
        end = max(end, message.log_time_ns)
        counts[message.topic] = counts.get(message.topic, 0) + 1
        n += 1
    return RecordingInfo(n, start, end, counts, False)
