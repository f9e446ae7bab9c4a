"""`arena track` as a subprocess on a small synthetic scene, checked against the scene's truth."""

from __future__ import annotations

import asyncio
import csv
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from arena.sim.ipwebcam.server import IpWebcamSim
from arena.sim.overhead.occlusion import cover_marker
from arena.sim.overhead.scenario import benchmark_spec, write_scene
from arena.vision.camera_model import CameraModel

REPO = Path(__file__).resolve().parent.parent
FRAMES = 24
HIDDEN = range(14, 20)  # frames in which robot r2's marker is painted over
KEYS = ["frame", "t", "robot", "marker_id", "x", "y", "yaw", "source"]


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory):
    """One standing and two driving robots, 24 frames; plus a copy with r2 covered for 0.2 s."""
    root = tmp_path_factory.mktemp("track")
    written = write_scene(root / "scene", benchmark_spec(robots=3, standing=1), FRAMES)
    truth_json = json.loads(written.truth_json.read_text())
    model = CameraModel.load(written.calibration)
    rvec = np.array(truth_json["extrinsics"]["rvec"])
    tvec = np.array(truth_json["extrinsics"]["tvec"])
    covered = written.root / "covered"
    covered.mkdir()
    for n, path in enumerate(sorted(written.frames.iterdir())):
        data = path.read_bytes()
        if n in HIDDEN:
            pose = next(p for p in truth_json["poses"] if p["frame"] == n and p["robot"] == "r2")
            data = cover_marker(data, pose["x"], pose["y"], 0.1, model, rvec, tvec)
        (covered / path.name).write_bytes(data)
    return written


def _track(scene, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-m", "arena", "track", *args],
        cwd=scene.root,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


def _truth(scene) -> dict[tuple[int, str], dict[str, str]]:
    with scene.truth_csv.open() as fh:
        return {(int(r["frame"]), r["robot"]): r for r in csv.DictReader(fh)}


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def _errors(line: dict, truth: dict) -> tuple[float, float]:
    row = truth[(line["frame"], line["robot"])]
    position = math.hypot(line["x"] - float(row["x"]), line["y"] - float(row["y"]))
    return position, abs(math.remainder(line["yaw"] - float(row["yaw"]), math.tau))


@pytest.mark.slow
def test_camera_only_folder_gives_one_line_per_robot_per_frame(scene, tmp_path: Path) -> None:
    out = tmp_path / "poses.jsonl"
    plot = tmp_path / "plot.png"
    preview = tmp_path / "preview.png"
    done = _track(
        scene,
        *("frames", "--config", "arena.toml", "--out", str(out), "--plot", str(plot)),
        *("--undistort-preview", str(preview)),
    )
    assert done.returncode == 0, done.stderr
    lines = _lines(out)
    assert len(lines) == 3 * FRAMES  # the lock frames are located too, once the world is locked
    assert all(list(line) == KEYS for line in lines)
    assert {line["source"] for line in lines} == {"camera"}
    assert {(line["robot"], line["marker_id"]) for line in lines} == {
        ("r1", 11),
        ("r2", 12),
        ("r3", 13),
    }
    for line in lines:
        assert line["t"] == pytest.approx(line["frame"] / 30.0, abs=1e-6)
    truth = _truth(scene)
    errors = [_errors(line, truth) for line in lines]
    assert max(p for p, _ in errors) < 0.008
    assert max(y for _, y in errors) < math.radians(0.5)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert cv2.imread(str(preview)).shape == (1080, 1920, 3)
    assert "24 frames" in done.stderr


@pytest.mark.slow
def test_odometry_fuses_bridges_a_covered_marker_and_rejects_bad_rows(
    scene, tmp_path: Path
) -> None:
    odometry = tmp_path / "odometry.csv"
    text = scene.odometry_csv.read_text()
    bad_rows = "0.5,r1,nan,1.0\n-0.1,r1,1.0,1.0\n0.6,r2,1e9,1e9\n0.7,ghost,1,1\nnot,a,row\n"
    odometry.write_text(text + bad_rows)
    out = tmp_path / "fused.jsonl"
    done = _track(
        scene, "covered", "--config", "arena.toml", "--odometry", str(odometry), "--out", str(out)
    )
    assert done.returncode == 0, done.stderr
    summary = next(line for line in done.stderr.splitlines() if line.startswith("odometry:"))
    for reason in ("1 NaN/inf", "1 negative time", "1 implausible wheel speed", "1 unknown robot"):
        assert reason in summary
    assert "1 malformed" in summary
    lines = _lines(out)
    assert len(lines) == 3 * FRAMES  # r2 keeps getting poses while covered
    by_key = {(line["frame"], line["robot"]): line for line in lines}
    truth = _truth(scene)
    for n in range(FRAMES):
        line = by_key[(n, "r2")]
        assert line["source"] == ("odometry" if n in HIDDEN else "fused")
        position, yaw = _errors(line, truth)
        assert position < (0.03 if n in HIDDEN else 0.008)
        assert yaw < math.radians(2.0 if n in HIDDEN else 0.5)
    assert {by_key[(n, "r1")]["source"] for n in range(FRAMES)} == {"fused"}


def test_called_from_python_it_returns(scene, tmp_path: Path) -> None:
    """As a program `arena track` ends its process at once when done; called with arguments
    from Python (a benchmark runs it so) it returns its exit code and the caller goes on."""
    from arena.__main__ import main

    out = tmp_path / "poses.jsonl"
    config = str(scene.root / "arena.toml")
    assert main(["track", str(scene.frames), "--config", config, "--out", str(out)]) == 0
    assert len(_lines(out)) == 3 * FRAMES


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["nowhere", "--config", "arena.toml", "--out", "p.jsonl"], "not an http(s) URL"),
        (["frames", "--config", "arena.toml", "--out", "p.jsonl", "--fps", "0"], "--fps"),
        (["frames", "--config", "missing.toml", "--out", "p.jsonl"], "file not found"),
        (["frames", "--config", "arena.toml", "--out", "no/dir/p.jsonl"], "does not exist"),
        (
            ["frames", "--config", "arena.toml", "--out", "p.jsonl", "--odometry", "truth.csv"],
            "header must be t,robot,omega_left,omega_right",
        ),
        (
            ["frames", "--config", "arena.toml", "--out", "p.jsonl", "--camera", "side"],
            "has no camera 'side'",
        ),
    ],
)
def test_bad_arguments_exit_2_with_one_line(scene, args: list[str], message: str) -> None:
    done = _track(scene, *args)
    assert done.returncode == 2
    assert message in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not (scene.root / "p.jsonl").exists()


@pytest.mark.slow
async def test_mjpeg_url_source_stops_after_max_frames(scene, tmp_path: Path) -> None:
    jpegs = [p.read_bytes() for p in sorted(scene.frames.iterdir())]
    sim = IpWebcamSim(jpegs, fps=30.0)
    await sim.start()
    out = tmp_path / "live.jsonl"
    try:
        process = await asyncio.create_subprocess_exec(
            *(sys.executable, "-m", "arena", "track", sim.url + "/video"),
            *("--config", "arena.toml", "--out", str(out), "--max-frames", "30"),
            cwd=scene.root,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            stdout=asyncio.subprocess.PIPE,
            stderr=asyncio.subprocess.PIPE,
        )
        _, stderr = await asyncio.wait_for(process.communicate(), 60)
    finally:
        await sim.stop()
    assert process.returncode == 0, stderr.decode()
    assert "track: 30 frames (" in stderr.decode() and " 'ok'" in stderr.decode()
    lines = _lines(out)
    standing = [line for line in lines if line["robot"] == "r1"]
    assert len(standing) >= 20
    times = [line["t"] for line in standing]
    assert times == sorted(times) and times[0] >= 0.0
    truth = _truth(scene)
    assert max(_errors({**line, "frame": 0}, truth)[0] for line in standing) < 0.008


@pytest.mark.slow
def test_video_file_uses_the_video_timestamps(scene, tmp_path: Path) -> None:
    video = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (1920, 1080))
    for path in sorted(scene.frames.iterdir()):
        writer.write(cv2.imread(str(path)))
    writer.release()
    out = tmp_path / "video.jsonl"
    done = _track(scene, str(video), "--config", "arena.toml", "--out", str(out))
    assert done.returncode == 0, done.stderr
    lines = _lines(out)
    assert len(lines) == 3 * FRAMES
    for line in lines:
        assert line["t"] == pytest.approx(line["frame"] / 15.0, abs=1e-3)  # the file's 15 fps
    standing = [line for line in lines if line["robot"] == "r1"]
    assert max(_errors(line, _truth(scene))[0] for line in standing) < 0.008
