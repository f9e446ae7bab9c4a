"""`arena calibrate capture`: resolve the camera, ask before overwriting, print live progress."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

from .boards import BoardSpec, BoardSpecError, parse_board
from .capture import CaptureSession, CaptureSettings, ViewVerdict, run_capture
from .coverage import coverage_map
from .registry import RegistryError, check_camera_id, load_registry, save_registry
from .sources import DeviceSnapshotSource, FrameError, HttpSnapshotSource, snapshot_url


def _error(message: str, code: int) -> int:
    """Print one error line; return the exit code."""
    print(f"arena calibrate capture: error: {message}", file=sys.stderr)
    return code


def _read_line() -> str | None:
    """One line from stdin, or None when there is no usable stdin (CI, closed, EOF)."""
    if sys.stdin is None:
        return None
    try:
        line = sys.stdin.readline()
    except (OSError, ValueError):
        return None
    return line if line else None


def _confirm(assume_yes: bool):
    """The overwrite question: --yes answers it; without a terminal answer it is no."""

    def confirm(folder: Path, old: list[Path]) -> bool:
        """Ask whether to replace the `old` files in `folder`."""
        if assume_yes:
            return True
        print(
            f"{folder} already has {len(old)} views/calibration files. Overwrite? [y/N] ",
            end="",
            flush=True,
        )
        answer = _read_line()
        if answer is None:
            print(f"\nnot overwriting {folder} (no answer on stdin; pass --yes)", file=sys.stderr)
            return False
        return answer.strip().lower() in ("y", "yes")

    return confirm


async def _wait_for_enter() -> bool:
    """Wait for Enter; False on EOF or when stdin is absent, which ends the capture."""
    print("press Enter to shoot (Ctrl-D to finish)", flush=True)
    return await asyncio.to_thread(_read_line) is not None


def _report(verdict: ViewVerdict, session: CaptureSession | None) -> None:
    """Print one frame's verdict, the running count, and the coverage map after each keep."""
    status = session.status() if session else ""
    print(f"{verdict.reason:<40} sharpness {verdict.sharpness:7.0f} | {status}", flush=True)
    if verdict.kept and session is not None:
        print(coverage_map(session.coverage()), flush=True)


def _source(text: str, photo: bool):
    """A device index or an IP Webcam URL as a frame source."""
    if text.strip().isdigit():
        return DeviceSnapshotSource(int(text))
    return HttpSnapshotSource(snapshot_url(text, photo))


def capture_command(args: argparse.Namespace) -> int:
    """Run `arena calibrate capture`; returns the exit code."""
    root = Path(args.root)
    registry_path = Path(args.registry) if args.registry else root / "cameras.toml"
    try:
        camera_id = check_camera_id(args.camera)
        registry = load_registry(registry_path)
        spec = parse_board(args.board)
    except (RegistryError, BoardSpecError) as err:
        return _error(str(err), 2)
    if args.count < 1 or (args.interval is not None and args.interval < 0):
        return _error("--count must be >= 1 and --interval >= 0", 2)
    source_text = args.url or registry.get(camera_id)
    if source_text is None:
        return _error(f"camera {camera_id!r} is not in {registry_path}; pass --url", 2)
    try:
        source = _source(source_text, args.photo)
    except ValueError as err:
        return _error(str(err), 2)
    if args.url and registry.get(camera_id) != args.url:
        registry[camera_id] = args.url
        try:
            save_registry(registry_path, registry)
        except OSError as err:
            return _error(f"cannot write {registry_path}: {err}", 1)
        print(f"registered camera {camera_id} -> {args.url} in {registry_path}")
    settings = CaptureSettings(args.count, args.blur_threshold, args.interval, args.max_frames)
    return _capture(source, root / camera_id, spec, settings, args.yes)


def _capture(
    source: DeviceSnapshotSource | HttpSnapshotSource,
    camera_root: Path,
    spec: BoardSpec,
    settings: CaptureSettings,
    yes: bool,
) -> int:
    """Open the source, run the capture loop and say what was kept; returns the exit code."""

    async def capture() -> CaptureSession | None:
        """Open the source and run the capture loop."""
        async with source:
            return await run_capture(
                source,
                camera_root,
                spec,
                settings,
                _confirm(yes),
                _wait_for_enter,
                _report,
            )

    try:
        session = asyncio.run(capture())
    except FrameError as err:
        return _error(str(err), 1)
    except OSError as err:
        return _error(f"cannot store views: {err}", 1)
    if session is None:
        return 1
    print(f"kept {session.kept} views in {session.folder}")
    print(f"next: arena calibrate run {session.folder} --board {spec.describe()}")
    return 0 if session.kept > 0 else 1
