"""`arena calibrate capture|run|convert|markers|board`: the calibration and printables toolkit."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from arena.cli.extras import require_tools


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `calibrate` and its five subcommands."""
    parser = subparsers.add_parser("calibrate", help="camera calibration and printable markers")
    commands = parser.add_subparsers(dest="calibrate_command", metavar="ACTION", required=True)

    capture = commands.add_parser("capture", help="capture calibration views from a camera")
    capture.add_argument("--camera", required=True, help="camera id (folder and registry name)")
    capture.add_argument("--url", help="IP Webcam base URL or snapshot URL, or a device index")
    capture.add_argument("--photo", action="store_true", help="use /photo.jpg (full resolution)")
    capture.add_argument("--board", default="chessboard:9x6:25mm", help="board spec")
    capture.add_argument("--root", default="calibrations", help="calibrations folder")
    capture.add_argument(
        "--registry", default=None, help="camera registry TOML (ROOT/cameras.toml)"
    )
    capture.add_argument("--interval", type=float, default=None, help="seconds between shots")
    capture.add_argument("--count", type=int, default=30, help="views to keep")
    capture.add_argument("--max-frames", type=int, default=None, help="give up after N frames")
    capture.add_argument("--blur-threshold", type=float, default=100.0, help="min Laplacian var")
    capture.add_argument("--yes", action="store_true", help="overwrite without asking")
    capture.set_defaults(run=run_capture)

    run = commands.add_parser("run", help="calibrate from a folder of views")
    run.add_argument("folder", type=Path)
    run.add_argument("--board", required=True, help="e.g. chessboard:9x6:25mm")
    run.add_argument("--out", type=Path, default=None, help="output folder (default: FOLDER)")
    run.add_argument("--pattern", default="*", help="file glob inside FOLDER (default: all)")
    run.add_argument("--min-views", type=int, default=10, help="refuse with fewer usable views")
    run.add_argument("--max-views", type=int, default=60, help="diverse subset size")
    run.add_argument("--fix-aspect-ratio", action="store_true", help="force fx = fy")
    run.add_argument(
        "--workers", type=int, default=None, help="worker threads (default: all cores)"
    )
    run.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    run.set_defaults(run=run_run)

    markers = commands.add_parser("markers", help="marker PNGs and a print-ready PDF")
    markers.add_argument("--dictionary", default="DICT_4X4_1000")
    markers.add_argument("--ids", required=True, help="e.g. 10-13 or 1,4,7-9")
    markers.add_argument("--size-mm", type=float, required=True, help="black square side")
    markers.add_argument("--page", default="A4", help="A4, A3 or Letter")
    markers.add_argument("--out", type=Path, default=Path("."))
    markers.set_defaults(run=run_markers)

    convert = commands.add_parser(
        "convert", help="write any calibration file Arena reads in Arena's own YAML format"
    )
    convert.add_argument("input", type=Path, help="a .yaml/.yml/.xml, .npz or .npy calibration")
    convert.add_argument("output", type=Path, help="the YAML file to write")
    convert.add_argument("--width", type=int, default=None, help="image width, if IN lacks it")
    convert.add_argument("--height", type=int, default=None, help="image height, if IN lacks it")
    convert.set_defaults(run=run_convert)

    board = commands.add_parser("board", help="a calibration board as an exact-scale PDF")
    board.add_argument(
        "spec", help="e.g. chessboard:7x4:50mm or charuco:5x7:40mm:20mm:DICT_6X6_250"
    )
    board.add_argument("--page", default="A4", help="A4, A3 or Letter")
    board.add_argument("--out", type=Path, default=Path("."))
    board.set_defaults(run=run_board)


def _fail(message: str, code: int = 1) -> int:
    """Print one error line and return the exit code."""
    print(f"arena calibrate: error: {message}", file=sys.stderr)
    return code


def _board(text: str):
    """Parse a board spec or return None after printing the reason."""
    from arena_calibration.boards import BoardSpecError, parse_board

    try:
        return parse_board(text)
    except BoardSpecError as err:
        _fail(str(err), 2)
        return None


def run_run(args: argparse.Namespace) -> int:
    """Calibrate from a folder of views."""
    require_tools("arena calibrate run", "tqdm", "PIL")
    import cv2

    from arena_calibration.images import ImageFolderError
    from arena_calibration.run import RunOptions, run_calibration
    from arena_calibration.solve import CalibrationFailedError

    spec = _board(args.board)
    if spec is None:
        return 2
    if args.min_views < 3 or args.max_views < args.min_views:
        return _fail("--min-views must be >= 3 and --max-views >= --min-views", 2)
    options = RunOptions(
        min_views=args.min_views,
        max_views=args.max_views,
        flags=cv2.CALIB_FIX_ASPECT_RATIO if args.fix_aspect_ratio else 0,
        workers=args.workers,
        progress=not args.no_progress,
        pattern=args.pattern,
    )
    try:
        report = run_calibration(args.folder, spec, args.out, options)
    except (ImageFolderError, CalibrationFailedError) as err:
        return _fail(str(err))
    except OSError as err:
        return _fail(f"cannot write the calibration: {err}")
    print(report.summary())
    return 0


def run_markers(args: argparse.Namespace) -> int:
    """Write marker PNGs and the packed PDF."""
    require_tools("arena calibrate markers", "fpdf")
    from arena_calibration.printables import PrintError, parse_ids, write_markers

    try:
        ids = parse_ids(args.ids)
        written = write_markers(args.dictionary, ids, args.size_mm, args.page, args.out)
    except PrintError as err:
        return _fail(str(err), 2)
    except OSError as err:
        return _fail(f"cannot write the markers: {err}")
    for path in written:
        print(f"wrote {path}")
    return 0


def run_convert(args: argparse.Namespace) -> int:
    """Read IN with the server's reader and write Arena's own YAML (with the image size)."""
    from arena_calibration.io import CalibrationError, convert_calibration

    given = (args.width, args.height)
    if (args.width is None) != (args.height is None):
        return _fail("give both --width and --height, or neither", 2)
    if args.width is not None and not (0 < args.width <= 100_000 and 0 < args.height <= 100_000):
        return _fail("--width and --height must be positive", 2)
    if args.output.suffix.lower() not in (".yaml", ".yml"):
        return _fail(f"{args.output}: the output is YAML: name it OUT.yaml", 2)
    try:
        size = convert_calibration(args.input, args.output, None if None in given else given)
    except CalibrationError as err:
        return _fail(str(err), 2)
    except OSError as err:
        return _fail(f"cannot write {args.output}: {err}")
    print(f"wrote {args.output} ({size[0]}x{size[1]})")
    return 0


def run_board(args: argparse.Namespace) -> int:
    """Write a board PDF."""
    require_tools("arena calibrate board", "fpdf")
    from arena_calibration.printables import PrintError, write_board

    spec = _board(args.spec)
    if spec is None:
        return 2
    try:
        path = write_board(spec, args.page, args.out)
    except PrintError as err:
        return _fail(str(err), 2)
    except OSError as err:
        return _fail(f"cannot write the board: {err}")
    print(f"wrote {path}")
    return 0


def run_capture(args: argparse.Namespace) -> int:
    """Capture calibration views from a camera."""
    from arena_calibration.capture_cli import capture_command

    return capture_command(args)
