"""Reading a few frames from a frame source, for the camera and simulator tests."""

from __future__ import annotations

import asyncio

from arena.vision.frames import Frame, FrameSource


async def take_frames(source: FrameSource, count: int, limit_s: float = 30.0) -> list[Frame]:
    """The next `count` frames of `source`, or TimeoutError after `limit_s`."""
    frames: list[Frame] = []
    async with asyncio.timeout(limit_s):
        async for frame in source.frames():
            frames.append(frame)
            if len(frames) == count:
                break
    return frames
