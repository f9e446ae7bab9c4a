"""arena track's decoding ahead: frames in order, decoded side by side in lower-priority threads."""

from __future__ import annotations

import asyncio
import os
import sys
import threading
from collections.abc import AsyncGenerator

import cv2
import numpy as np
import pytest

from arena.cli.track_run import _decoded
from arena.threads import lower_priority
from arena.vision.frames import Frame


async def _jpegs(count: int) -> AsyncGenerator[Frame, None]:
    for n in range(count):
        image = np.full((48, 64), n * 20, np.uint8)
        ok, data = cv2.imencode(".jpg", image)
        assert ok
        yield Frame(n, n / 30, data=data.tobytes())


def test_frames_come_in_order_with_their_pixels() -> None:
    async def take() -> list[tuple[int, int]]:
        return [
            (frame.seq, int(np.median(gray)))
            async for frame, gray in _decoded(_jpegs(12), ahead=3)
            if gray is not None
        ]

    taken = asyncio.run(take())
    assert [seq for seq, _ in taken] == list(range(12))
    assert all(abs(level - seq * 20) <= 2 for seq, level in taken)


@pytest.mark.skipif(sys.platform != "linux", reason="a thread's own nice value is Linux's")
def test_only_the_decoding_thread_is_lowered() -> None:
    main = os.getpriority(os.PRIO_PROCESS, 0)
    seen: list[int] = []

    def decoder() -> None:
        before = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
        lower_priority()
        seen.append(os.getpriority(os.PRIO_PROCESS, threading.get_native_id()) - before)

    thread = threading.Thread(target=decoder)
    thread.start()
    thread.join()
    assert seen == [min(10, 19 - main)]  # nice values stop at 19
    assert os.getpriority(os.PRIO_PROCESS, 0) == main  # the process (this thread) is not
