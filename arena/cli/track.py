"""`arena track`: localize robots offline from a folder, video, MJPEG URL or device; JSON lines out."""

from __future__ import annotations

import argparse
import ctypes
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from arena.cli.extras import require_tools

# mallopt's parameters (glibc's malloc.h).
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3

if TYPE_CHECKING:
    from collections.abc import Callable, Coroutine
    from typing import Any, TextIO

    from arena.cli.track_cameras import MultiCameraTracker
    from arena.cli.track_run import OfflineTracker
    from arena.config import ArenaConfig, CameraConfig
    from arena.vision.frames import FrameSource
    from arena.vision.processor import FrameProcessor


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add the `track` subcommand."""
    parser = subparsers.add_parser(
        "track",
        help="track robots in recorded or live frames, write poses as JSON lines",
        description="One JSON line per robot per frame: frame, t, robot, marker_id, x, y, yaw, "
        "source (camera, odometry or fused).",
    )
    parser.add_argument(
        "source",
        metavar="SOURCE",
        nargs="?",
        default=None,
        help="image folder, video file, URL or device (default: every [[cameras]] entry from its "
        "own source, frames aligned by index, into one set of tracks)",
    )
    parser.add_argument(
        "--config", default=None, help="path to arena.toml (default: $ARENA_CONFIG or ./arena.toml)"
    )
    parser.add_argument(
        "--fps",
        type=float,
        default=None,
        help="frame rate of an image folder (default 30; a video's own timestamps win)",
    )
    parser.add_argument("--odometry", type=Path, help="CSV t,robot,omega_left,omega_right")
    parser.add_argument("--out", required=True, type=Path, help="poses.jsonl to write")
    parser.add_argument("--plot", type=Path, help="PNG of x, y, yaw over time per source")
    parser.add_argument(
        "--undistort-preview", type=Path, help="PNG of one undistorted frame with overlays"
    )
    parser.add_argument(
        "--camera",
        help="which [[cameras]] calibration to use with SOURCE (default: the first); without "
        "SOURCE, track only this camera",
    )
    parser.add_argument(
        "--max-frames", type=int, default=None, help="stop after N frames (live sources)"
    )
    parser.add_argument(
        "--data-dir",
        default=None,
        help="the server's data directory, whose floor_map.json places the cameras with "
        "[world] map_markers (default: $ARENA_DATA_DIR, config, .arena)",
    )
    parser.add_argument(
        "--remap",
        action="store_true",
        help="with [world] map_markers: map the floor from the first frames even when the data "
        "directory has a floor map",
    )
    # Everything it opened is closed when it returns: the interpreter's teardown of numpy, OpenCV
    # and the rest (30-60 ms) would only lengthen every offline run (arena.__main__.exit_at_once).
    parser.set_defaults(run=run, exit_at_once=True)


def _fail(message: str) -> int:
    """Print one error line and return exit code 2."""
    print(f"arena track: {message}", file=sys.stderr)
    return 2


def _option_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the options (checked before anything is opened), or None."""
    if args.fps is not None and not 0 < args.fps <= 10_000:
        return f"--fps must be a positive frame rate, not {args.fps}"
    if args.max_frames is not None and args.max_frames < 1:
        return f"--max-frames must be at least 1, not {args.max_frames}"
    if args.plot is not None:
        require_tools("arena track --plot", "matplotlib")
    for option, path in (("--out", args.out), ("--plot", args.plot)):
        if path is not None and not path.resolve().parent.is_dir():
            return f"{option} {path}: folder {path.parent} does not exist"
    return None


def _camera(config: ArenaConfig, args: argparse.Namespace) -> CameraConfig | str:
    """The calibrated camera `--camera` names (default: the first), or why there is none."""
    cameras = [c for c in config.cameras if args.camera in (None, c.name)]
    if not cameras:
        wanted = f"camera {args.camera!r}" if args.camera else "any [[cameras]]"
        return f"{args.config}: has no {wanted}"
    camera = cameras[0]
    if camera.calibration is None:
        return f"{args.config}: camera {camera.name!r} has no calibration"
    return camera


def run(args: argparse.Namespace) -> int:
    """Validate the arguments, then track; exit 2 with one line on bad input."""
    import os

    from arena.config import load_layered
    from arena.config.calibration import CalibrationError
    from arena.tracking.odometry_csv import OdometryFileError, read_odometry
    from arena.vision.camera_model import CameraModel
    from arena.vision.frames import SourceError
    from arena.vision.sources import open_source

    problem = _option_problem(args)
    if problem:
        return _fail(problem)
    # ConfigError -> exit 2 in main(); the ARENA_* variables win over the file, as for serve.
    config = load_layered(
        args.config, {"server.data_dir": ("--data-dir", args.data_dir)}, os.environ
    )
    if args.source is None:
        return _run_cameras(config, args)
    camera = _camera(config, args)
    if isinstance(camera, str):
        return _fail(camera)
    assert camera.calibration is not None  # _camera refuses a camera without one

    def open_given() -> FrameSource:
        return open_source(
            args.source,
            mode=camera.mode,
            fps=args.fps,
            width=camera.width,
            height=camera.height,
            focus=camera.focus,
            latency_s=camera.latency_s,
        )

    try:
        model = CameraModel.load(camera.calibration)
        source = open_given()
        log = read_odometry(args.odometry, config) if args.odometry else None
    except (CalibrationError, SourceError, OdometryFileError) as err:
        return _fail(str(err))
    if log is not None:
        print(log.summary(), file=sys.stderr)

    from arena.cli.track_run import OfflineTracker

    tracker = OfflineTracker(config, camera, model, log, preview=args.undistort_preview)

    async def track(out: TextIO) -> str:
        """With map markers: place the camera by the saved map, or map the floor from the
        first frames and track from the start (a file is opened again, a live source goes on)."""
        nonlocal source
        if _to_map(config, args, tracker.processor):
            from arena.cli.track_cameras import _aligned
            from arena.cli.track_map import map_floor

            processors = {camera.name: tracker.processor}
            await map_floor(config, processors, _aligned({camera.name: source}))
            if not source.live:
                source = open_given()
        return await tracker.run(source, out, args.max_frames)

    return _write_tracks(args, config, tracker, track)


def _to_map(config: ArenaConfig, args: argparse.Namespace, *processors: FrameProcessor) -> bool:
    """With `[world] map_markers`: place the cameras by the data dir's floor map (unless
    --remap); whether the floor is still to be mapped from the first frames."""
    from arena.cli.track_map import saved_map, wants_map

    if not wants_map(config):
        return False
    floor_map = None if args.remap else saved_map(config)
    if floor_map is None:
        return True
    for processor in processors:
        processor.set_floor_map(floor_map)
    return False


def _write_tracks(
    args: argparse.Namespace,
    config: ArenaConfig,
    tracker: OfflineTracker | MultiCameraTracker,
    track: Callable[[TextIO], Coroutine[Any, Any, str]],
) -> int:
    """Run `track` into --out, then say how it went and draw --plot."""
    import asyncio

    import cv2

    # The loop reads, locates and fuses in threads of its own (arena.cli.track_run); OpenCV's
    # pool inside each call only contends with them for the same cores, and its idle workers
    # spin: 200 frames of a 1080p scene took 0.6 s more CPU with it (2 cores).
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    _keep_freed_memory()
    try:
        with args.out.open("w", encoding="utf-8") as out:
            summary = asyncio.run(track(out))
    except OSError as err:
        return _fail(f"{args.out}: {err}")
    finally:
        cv2.setNumThreads(threads)
    print(summary, file=sys.stderr)
    if tracker.preview is not None:
        print(
            f"arena track: {tracker.preview} not written: no frame had a locked world frame and "
            "markers",
            file=sys.stderr,
        )
    if args.plot is not None:
        from arena.cli.track_plot import plot_tracks

        plot_tracks(tracker.history, args.plot, config)
    return 0


def _keep_freed_memory() -> None:
    """Have glibc's malloc keep freed memory for the rest of the process (which ends after the
    run): each 1080p frame's 2 MB of pixels was otherwise mapped afresh or trimmed and faulted in
    again, 110 page faults a frame, about 5 % of `arena track`'s CPU."""
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc
        return
    mallopt(_M_MMAP_THRESHOLD, 64 << 20)
    mallopt(_M_TRIM_THRESHOLD, 256 << 20)


def _cameras(config: ArenaConfig, args: argparse.Namespace) -> list[CameraConfig] | str:
    """Every camera (or the one `--camera` names), all calibrated, or why not."""
    cameras = [c for c in config.cameras if args.camera in (None, c.name)]
    if not cameras:
        wanted = f"camera {args.camera!r}" if args.camera else "any [[cameras]]"
        return f"{args.config}: has no {wanted}"
    uncalibrated = [c.name for c in cameras if c.calibration is None]
    if uncalibrated:
        return f"{args.config}: camera {uncalibrated[0]!r} has no calibration"
    return cameras


def _run_cameras(config: ArenaConfig, args: argparse.Namespace) -> int:
    """Without SOURCE: every configured camera (or `--camera`) from its own source."""
    from arena.config.calibration import CalibrationError
    from arena.tracking.odometry_csv import OdometryFileError, read_odometry
    from arena.vision.camera_model import CameraModel
    from arena.vision.frames import SourceError
    from arena.vision.sources import open_source

    if args.undistort_preview is not None:
        return _fail("--undistort-preview needs SOURCE (it shows one camera's frame)")
    cameras = _cameras(config, args)
    if isinstance(cameras, str):
        return _fail(cameras)

    def open_sources() -> dict[str, FrameSource]:
        return {
            camera.name: open_source(
                camera.source,
                mode=camera.mode,
                fps=args.fps or camera.fps,
                width=camera.width,
                height=camera.height,
                focus=camera.focus,
                base_dir=config.path.parent,
                latency_s=camera.latency_s,
            )
            for camera in cameras
        }

    models: dict[str, tuple[CameraConfig, CameraModel]] = {}
    try:
        for camera in cameras:
            assert camera.calibration is not None
            models[camera.name] = (camera, CameraModel.load(camera.calibration))
        sources = open_sources()
        log = read_odometry(args.odometry, config) if args.odometry else None
    except (CalibrationError, SourceError, OdometryFileError) as err:
        return _fail(str(err))
    if log is not None:
        print(log.summary(), file=sys.stderr)

    from arena.cli.track_cameras import MultiCameraTracker

    tracker = MultiCameraTracker(config, models, log)

    async def track(out: TextIO) -> str:
        """Map the floor markers from the first frames (if any are configured), then track
        from the start: files are opened again, live sources go on."""
        again = sources
        if _to_map(config, args, *tracker.processors.values()):
            await tracker.map_floor(sources)
            if not any(source.live for source in sources.values()):
                again = open_sources()
        return await tracker.run(again, out, args.max_frames)

    return _write_tracks(args, config, tracker, track)
