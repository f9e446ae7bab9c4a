"""Frames stamped with the kernel's receive time, not when the event loop got round to them."""

from __future__ import annotations

import asyncio
import select
import socket
import sys
import threading
import time
from collections.abc import Iterator

import pytest

from arena.vision.arrivals import ArrivalSocket, ArrivalSockets
from arena.vision.frames import Frame
from arena.vision.sources_http import MjpegSource, ShotSource
from tests.test_sources import JPEGS

pytestmark = pytest.mark.skipif(sys.platform != "linux", reason="receive stamps are Linux's")

SLACK_S = 1e-3  # the wall clock read beside the monotonic one to convert the kernel's stamp
BUSY_S = 0.05  # how long the reader is kept from reading data that has arrived


def _pair() -> tuple[ArrivalSockets, ArrivalSocket, socket.socket]:
    stamps = ArrivalSockets()
    with socket.create_server(("127.0.0.1", 0)) as server:
        client = stamps((socket.AF_INET, socket.SOCK_STREAM, 0, "", ()))
        client.connect(server.getsockname())
        peer, _ = server.accept()
    return stamps, client, peer


@pytest.fixture(scope="module", autouse=True)
def kernel_stamping() -> Iterator[None]:
    """Linux turns packet stamping on a moment after the first socket asks for it (deferred
    work): a pair kept open that has seen a stamp keeps it on for the tests."""
    stamps, client, peer = _pair()
    with client, peer:
        deadline = time.monotonic() + 30.0
        while stamps.arrival() is None:
            assert time.monotonic() < deadline, "the kernel never stamped a packet"
            peer.sendall(b"x")
            client.recv(16)
        yield


@pytest.mark.parametrize("read", ["recv", "recv_into"])
def test_a_socket_knows_when_the_data_it_read_arrived(read: str) -> None:
    stamps, client, peer = _pair()
    with client, peer:
        assert client.stamping and stamps.arrival() is None
        for size in (10, 40_000):  # one packet, several (all sent before sendall returns)
            before = time.monotonic()
            peer.sendall(b"x" * size)
            sent = time.monotonic()
            time.sleep(BUSY_S)  # the reader is busy: the data waits
            got = 0
            while got < size:
                select.select([client], [], [])
                if read == "recv":
                    got += len(client.recv(1 << 20))
                else:
                    got += client.recv_into(bytearray(1 << 20))
            arrival = stamps.arrival()
            assert arrival is not None
            assert before - SLACK_S <= arrival <= sent + SLACK_S


def test_a_read_without_a_stamp_leaves_no_older_one() -> None:
    stamps, client, peer = _pair()
    with client, peer:
        peer.sendall(b"x")
        client.recv(16)
        assert stamps.arrival() is not None
        client.setsockopt(socket.SOL_SOCKET, 35, 0)  # SO_TIMESTAMPNS off: the kernel stamps none
        peer.sendall(b"y")
        assert client.recv(16) == b"y"
        assert stamps.arrival() is None


class _Camera(threading.Thread):
    """A camera on a plain socket: answers `/video` with a multipart stream and `/shot.jpg` with
    one JPEG, each part or shot sent only when `go` is set; `sent` holds when it was sent."""

    def __init__(self) -> None:
        super().__init__(daemon=True)
        self.server = socket.create_server(("127.0.0.1", 0))
        self.url = f"http://127.0.0.1:{self.server.getsockname()[1]}"
        self.go = threading.Semaphore(0)
        self.asked = threading.Semaphore(0)  # released when a request has been read
        self.sent: list[tuple[float, float]] = []
        self.sent_one = threading.Semaphore(0)

    def run(self) -> None:
        with self.server:
            while True:
                try:
                    conn, _ = self.server.accept()
                except OSError:
                    return
                with conn:
                    self._serve(conn)

    def _serve(self, conn: socket.socket) -> None:
        request = b""
        while b"\r\n\r\n" not in request:
            request += conn.recv(4096)
        self.asked.release()
        jpeg = JPEGS[0]
        if request.startswith(b"GET /video"):
            conn.sendall(
                b"HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace;boundary=part\r\n"
                b"Connection: close\r\n\r\n"
            )
            head = b"--part\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(jpeg)
            while self.go.acquire():
                self._send(conn, head + jpeg + b"\r\n")
        else:
            self.go.acquire()
            head = b"HTTP/1.1 200 OK\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n" % len(
                jpeg
            )
            self._send(conn, head + b"Connection: close\r\n\r\n" + jpeg)

    def _send(self, conn: socket.socket, data: bytes) -> None:
        before = time.monotonic()
        conn.sendall(data)
        self.sent.append((before, time.monotonic()))
        self.sent_one.release()

    def send_while_busy(self) -> float:
        """Send one part or shot while this thread's event loop is kept busy; when it ended."""
        self.go.release()
        self.sent_one.acquire()  # blocks the loop: the data arrives while nobody reads it
        time.sleep(BUSY_S)
        return time.monotonic()


async def test_a_stream_part_is_stamped_when_it_arrived_not_when_the_busy_loop_read_it() -> None:
    camera = _Camera()
    camera.start()
    source = MjpegSource(camera.url + "/video", latency_s=0.02)
    frames = source.frames()
    try:
        camera.go.release()
        await anext(frames)
        for _ in range(3):
            busy_until = camera.send_while_busy()
            frame: Frame = await anext(frames)
            before, after = camera.sent[-1]
            arrival = frame.t + 0.02
            assert before - SLACK_S <= arrival <= after + SLACK_S
            assert busy_until - arrival >= BUSY_S - SLACK_S
    finally:
        await frames.aclose()
        camera.server.close()


async def test_a_shot_is_stamped_when_it_arrived_not_when_the_busy_loop_read_it() -> None:
    camera = _Camera()
    camera.start()
    frames = ShotSource(camera.url).frames()
    try:
        for _ in range(2):
            taking = asyncio.ensure_future(anext(frames))
            await asyncio.to_thread(camera.asked.acquire)
            busy_until = camera.send_while_busy()
            frame: Frame = await taking
            before, after = camera.sent[-1]
            assert not frame.stamped
            assert before - SLACK_S <= frame.t <= after + SLACK_S
            assert busy_until - frame.t >= BUSY_S - SLACK_S
    finally:
        await frames.aclose()
        camera.server.close()
