"""`arena calibrate capture` against a real aiohttp IP-Webcam stand-in on 127.0.0.1."""

from __future__ import annotations

import asyncio
import itertools
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from aiohttp import web
from aiohttp.test_utils import TestServer

from arena.__main__ import main
from arena_calibration.boards import parse_board
from arena_calibration.registry import RegistryError, load_registry, save_registry
from arena_calibration.sources import snapshot_url
from arena_calibration.synthetic import (
    PinholeCamera,
    chessboard_texture,
    degrade,
    random_pose,
    render_view,
    undistorted_rays,
)

BOARD = "chessboard:9x6:25mm"
REPO = Path(__file__).resolve().parent.parent


def _frames() -> tuple[list[bytes], list[str]]:
    """JPEG frames the fake camera serves in order, and what capture should make of each."""
    spec = parse_board(BOARD)
    camera = PinholeCamera(
        np.array([[600.0, 0, 320], [0, 600.0, 240], [0, 0, 1]]), np.zeros(5), (640, 480)
    )
    texture = chessboard_texture(spec, 30)
    plane = (
        texture.image.shape[1] * texture.metres_per_px,
        texture.image.shape[0] * texture.metres_per_px,
    )
    rays = undistorted_rays(camera)
    rng = np.random.default_rng(5)
    views = [render_view(texture, rays, *random_pose(rng, camera, plane)) for _ in range(4)]
    sharp = [degrade(v, rng, 0.6, 1.0) for v in views]
    blurry = degrade(views[1], rng, 4.0, 1.0)
    empty = np.full((480, 640), 200, np.uint8)
    cv2.putText(empty, "no board here", (50, 240), cv2.FONT_HERSHEY_SIMPLEX, 2, 0, 5)
    sequence = [
        (sharp[0], "kept"),
        (sharp[0], "duplicate"),
        (blurry, "blurry"),
        (sharp[1], "kept"),
        (empty, "no board"),
        (sharp[2], "kept"),
        (sharp[3], "kept"),
    ]
    return [cv2.imencode(".jpg", f)[1].tobytes() for f, _ in sequence], [w for _, w in sequence]


@dataclass(frozen=True)
class ShotCamera:
    """A fake phone camera at `url` serving /shot.jpg; `served` counts and times its requests."""

    url: str
    served: dict[str, Any]


@pytest.fixture
async def shot_camera():
    """An aiohttp server on 127.0.0.1 serving the frames as /shot.jpg, one per request."""
    frames, _ = _frames()
    served = {"count": 0, "times": [], "paths": []}

    async def shot(request: web.Request) -> web.Response:
        """The next frame; the last one repeats."""
        served["times"].append(time.monotonic())
        served["paths"].append(request.path)
        index = min(served["count"], len(frames) - 1)
        served["count"] += 1
        return web.Response(body=frames[index], content_type="image/jpeg")

    app = web.Application()
    app.router.add_get("/shot.jpg", shot)
    app.router.add_get("/photo.jpg", shot)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    port = server.port
    yield ShotCamera(f"http://127.0.0.1:{port}", served)
    await server.close()


def _capture_argv(root: Path, *extra: str) -> list[str]:
    """Interval-mode capture arguments (never waits for Enter)."""
    return [
        "calibrate",
        "capture",
        "--camera",
        "phone1",
        "--root",
        str(root),
        "--board",
        BOARD,
        "--interval",
        "0",
        "--count",
        "4",
        "--max-frames",
        "12",
        *extra,
    ]


async def test_capture_keeps_sharp_new_views(shot_camera, tmp_path: Path, capsys) -> None:
    """Blurry, duplicate and board-less frames are rejected; 4 views stored as NNN.jpg."""
    code = await asyncio.to_thread(main, _capture_argv(tmp_path, "--url", shot_camera.url))
    assert code == 0
    out = capsys.readouterr().out
    _, expected = _frames()
    assert shot_camera.served["count"] == len(expected)  # stopped as soon as 4 views were kept
    folder = tmp_path / "phone1" / "640x480"
    assert sorted(p.name for p in folder.iterdir()) == ["000.jpg", "001.jpg", "002.jpg", "003.jpg"]
    assert "blurry (sharpness" in out and "duplicate (of 000.jpg)" in out and "no board" in out
    assert "kept 4/4" in out and "coverage" in out
    # After each kept view, the map of image regions the board has covered so far (8x6 cells).
    maps = re.findall(r"^[#.]{8}$", out, re.MULTILINE)
    assert len(maps) == 4 * 6 and "#" in "".join(maps) and "." in "".join(maps)
    assert load_registry(tmp_path / "cameras.toml") == {"phone1": shot_camera.url}
    assert set(shot_camera.served["paths"]) == {"/shot.jpg"}


async def test_registry_url_reused_and_overwrite_needs_yes(
    shot_camera, tmp_path: Path, capsys
) -> None:
    """Second capture takes the URL from the registry; it refuses to overwrite without --yes."""
    assert await asyncio.to_thread(main, _capture_argv(tmp_path, "--url", shot_camera.url)) == 0
    folder = tmp_path / "phone1" / "640x480"
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    shot_camera.served["count"] = 0
    # No --url: the registry supplies it. No --yes and no stdin answer: nothing is touched.
    assert await asyncio.to_thread(main, _capture_argv(tmp_path)) == 1
    assert "pass --yes" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before
    shot_camera.served["count"] = 3
    assert await asyncio.to_thread(main, _capture_argv(tmp_path, "--yes", "--count", "2")) == 0
    assert sorted(p.name for p in folder.iterdir()) == ["000.jpg", "001.jpg"]
    assert (folder / "000.jpg").read_bytes() != before["000.jpg"]


async def test_enter_mode_without_stdin_does_not_hang(shot_camera, tmp_path: Path) -> None:
    """Without --interval and with no stdin, capture ends at once instead of blocking."""
    argv = [
        "calibrate",
        "capture",
        "--camera",
        "cam",
        "--root",
        str(tmp_path),
        "--url",
        shot_camera.url,
    ]
    code = await asyncio.wait_for(asyncio.to_thread(main, argv), timeout=10)
    assert code == 1 and shot_camera.served["count"] == 0


async def test_unreachable_camera_fails_cleanly(tmp_path: Path, capsys) -> None:
    """A closed loopback port: a clear error after a few attempts, exit 1."""
    argv = _capture_argv(tmp_path, "--url", "http://127.0.0.1:9")
    assert await asyncio.to_thread(main, argv) == 1
    assert "127.0.0.1:9/shot.jpg" in capsys.readouterr().err


def test_unknown_camera_and_bad_id(tmp_path: Path, capsys) -> None:
    """A camera missing from the registry and an id that is not a safe folder name: exit 2."""
    assert main(["calibrate", "capture", "--camera", "nope", "--root", str(tmp_path)]) == 2
    assert "is not in" in capsys.readouterr().err
    assert main(["calibrate", "capture", "--camera", "../x", "--root", str(tmp_path)]) == 2
    assert "camera id" in capsys.readouterr().err


def test_registry_round_trip_and_validation(tmp_path: Path) -> None:
    """Ids and URLs survive a save/load; malformed files name the key."""
    path = tmp_path / "cameras.toml"
    save_registry(path, {"top": "http://192.0.2.1:8080", "desk": "0", "q": 'a"b\\c'})
    assert load_registry(path) == {"top": "http://192.0.2.1:8080", "desk": "0", "q": 'a"b\\c'}
    path.write_text("[cameras.top]\nsource = 5\n")
    with pytest.raises(RegistryError, match=r"cameras\.top\.source"):
        load_registry(path)
    path.write_text("[cameras\n")
    with pytest.raises(RegistryError, match="cannot read"):
        load_registry(path)


def test_snapshot_url() -> None:
    """Base URLs get /shot.jpg or /photo.jpg; explicit .jpg URLs stay; other schemes refused."""
    assert snapshot_url("http://10.0.0.2:8080") == "http://10.0.0.2:8080/shot.jpg"
    assert snapshot_url("http://10.0.0.2:8080/", True) == "http://10.0.0.2:8080/photo.jpg"
    assert snapshot_url("http://h/photo.jpg") == "http://h/photo.jpg"
    with pytest.raises(ValueError, match="expected http"):
        snapshot_url("rtsp://h/stream")


async def _arena(root: Path, stdin: bytes, *args: str) -> tuple[int, str]:
    """Run `python -m arena calibrate capture` as a real process with `stdin` piped in."""
    import sys

    process = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "arena",
        "calibrate",
        "capture",
        "--camera",
        "phone1",
        "--root",
        str(root),
        "--board",
        BOARD,
        *args,
        stdin=asyncio.subprocess.PIPE,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.STDOUT,
        cwd=REPO,
    )
    out, _ = await asyncio.wait_for(process.communicate(stdin), timeout=60)
    return process.returncode, out.decode()


@pytest.mark.slow
async def test_enter_mode_and_overwrite_answer_from_stdin(shot_camera, tmp_path: Path) -> None:
    """Each Enter shoots one frame and EOF ends; a typed `n` keeps, a typed `y` replaces."""
    code, out = await _arena(tmp_path, b"\n\n\n\n", "--url", shot_camera.url)
    assert code == 0, out
    assert (
        shot_camera.served["count"] == 4
    )  # four Enters, four frames: kept, duplicate, blurry, kept
    folder = tmp_path / "phone1" / "640x480"
    assert sorted(p.name for p in folder.iterdir()) == ["000.jpg", "001.jpg"]
    shot_camera.served["count"] = 5
    code, out = await _arena(tmp_path, b"\nn\n")
    assert code == 1 and "Overwrite? [y/N]" in out
    assert sorted(p.name for p in folder.iterdir()) == ["000.jpg", "001.jpg"]
    first = (folder / "000.jpg").read_bytes()
    code, out = await _arena(tmp_path, b"\ny\n")
    assert code == 0, out
    assert sorted(p.name for p in folder.iterdir()) == ["000.jpg"]
    assert (folder / "000.jpg").read_bytes() != first


async def test_snapshot_source_reads_large_bodies_and_rejects_bad_ones(tmp_path: Path) -> None:
    """A 1920x1080 JPEG arrives whole; HTTP errors, non-images and oversize bodies are FrameErrors."""
    import arena_calibration.sources as sources

    rng = np.random.default_rng(1)
    big = cv2.imencode(".jpg", rng.integers(0, 255, (1080, 1920, 3), np.uint8))[1].tobytes()

    async def photo(_request: web.Request) -> web.StreamResponse:
        """A large body sent in small pieces, as a phone on Wi-Fi would."""
        response = web.StreamResponse(headers={"Content-Type": "image/jpeg"})
        await response.prepare(_request)
        for start in range(0, len(big), 50_000):
            await response.write(big[start : start + 50_000])
        return response

    async def text(_request: web.Request) -> web.Response:
        """Not an image."""
        return web.Response(text="hello")

    async def gone(_request: web.Request) -> web.Response:
        """A missing endpoint."""
        return web.Response(status=404)

    app = web.Application()
    app.router.add_get("/photo.jpg", photo)
    app.router.add_get("/text.jpg", text)
    app.router.add_get("/gone.jpg", gone)
    server = TestServer(app, host="127.0.0.1")
    await server.start_server()
    base = f"http://127.0.0.1:{server.port}"
    try:
        async with sources.HttpSnapshotSource(snapshot_url(base, True)) as source:
            assert (await source.grab()).shape == (1080, 1920, 3)
        for path, message in (("/text.jpg", "not a decodable image"), ("/gone.jpg", "HTTP 404")):
            async with sources.HttpSnapshotSource(base + path) as source:
                with pytest.raises(sources.FrameError, match=message):
                    await source.grab()
        limit = sources.MAX_SNAPSHOT_BYTES
        sources.MAX_SNAPSHOT_BYTES = 100_000
        try:
            async with sources.HttpSnapshotSource(base + "/photo.jpg") as source:
                with pytest.raises(sources.FrameError, match="larger than"):
                    await source.grab()
        finally:
            sources.MAX_SNAPSHOT_BYTES = limit
    finally:
        await server.close()


async def test_interval_paces_shots_and_stops_at_count(shot_camera, tmp_path: Path) -> None:
    """--interval 0.4: requests at least 0.4 s apart; no extra wait once --count views are kept."""
    argv = _capture_argv(tmp_path, "--url", shot_camera.url, "--count", "2")
    argv[argv.index("--interval") + 1] = "0.4"
    code = await asyncio.to_thread(main, argv)
    finished = time.monotonic()
    assert code == 0
    times = shot_camera.served["times"]
    assert len(times) == 4  # kept, duplicate, blurry, kept
    assert min(b - a for a, b in itertools.pairwise(times)) >= 0.4
    assert finished - times[-1] < 0.35


def test_missing_video_device_fails_cleanly(tmp_path: Path, capsys) -> None:
    """A device index with no camera behind it: one clear line, exit 1, no views folder."""
    argv = ["calibrate", "capture", "--camera", "desk", "--root", str(tmp_path), "--url", "97"]
    assert main([*argv, "--interval", "0"]) == 1
    assert "video device 97 cannot be opened" in capsys.readouterr().err
    assert not (tmp_path / "desk").exists()


async def test_photo_flag_uses_full_resolution_endpoint(shot_camera, tmp_path: Path) -> None:
    """--photo fetches IP Webcam's /photo.jpg (full resolution) instead of /shot.jpg."""
    code = await asyncio.to_thread(
        main, _capture_argv(tmp_path, "--url", shot_camera.url, "--photo")
    )
    assert code == 0
    assert shot_camera.served["paths"] and set(shot_camera.served["paths"]) == {"/photo.jpg"}
