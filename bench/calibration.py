"""Benchmark: `arena calibrate run` on 250 synthetic 1920x1080 chessboard views; prints JSON."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from arena_calibration.boards import parse_board  # noqa: E402
from arena_calibration.io import load_calibration  # noqa: E402
from arena_calibration.synthetic import PinholeCamera, chessboard_texture, write_views  # noqa: E402

BOARD = "chessboard:9x6:25mm"
CAMERA = PinholeCamera(
    np.array([[1450.0, 0.0, 955.0], [0.0, 1445.0, 545.0], [0.0, 0.0, 1.0]]),
    np.array([-0.28, 0.11, 0.0006, -0.0004, -0.02]),
    (1920, 1080),
)


def main() -> int:
    """Generate the views (untimed), time the CLI run, print one JSON object."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--views", type=int, default=250)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="calib-bench-") as temp:
        folder = Path(temp) / "views"
        started = time.perf_counter()
        texture = chessboard_texture(parse_board(BOARD), px_per_square=60)
        write_views(folder, texture, CAMERA, args.views, seed=args.seed, noise_sigma=2.5)
        generate_s = time.perf_counter() - started
        command = [
            sys.executable,
            "-m",
            "arena",
            "calibrate",
            "run",
            str(folder),
            "--board",
            BOARD,
            "--no-progress",
        ]
        started = time.perf_counter()
        done = subprocess.run(command, cwd=REPO, capture_output=True, text=True, check=False)
        elapsed = time.perf_counter() - started
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return 1
        matrix, dist, _size, rms = load_calibration(folder / "calibration.yaml")
        summary = done.stdout.splitlines()[0]
        # The same run without the diverse subset: every detected view goes into the solver.
        started = time.perf_counter()
        everything = [*command, "--max-views", str(args.views), "--out", str(Path(temp) / "all")]
        subprocess.run(everything, cwd=REPO, capture_output=True, text=True, check=True)
        elapsed_all = time.perf_counter() - started
        _m, _d, _s, rms_all = load_calibration(Path(temp) / "all" / "calibration.yaml")
        found = int(summary.split("board found in ")[1].split(" ")[0])
        used = int(summary.split(" over ")[1].split(" ")[0])
    truth = CAMERA.camera_matrix

    def error_pct(row: int, col: int) -> float:
        """Relative error of one intrinsic, percent."""
        return round(100 * abs(matrix[row, col] - truth[row, col]) / truth[row, col], 4)

    print(
        json.dumps(
            {
                "benchmark": "calibration",
                "views": args.views,
                "image_size": list(CAMERA.size),
                "cores": os.cpu_count(),
                "time_s": round(elapsed, 2),
                "target_s": 60,
                "time_all_views_s": round(elapsed_all, 2),
                "rms_all_views_px": round(rms_all, 4),
                "generate_s": round(generate_s, 2),
                "board_found": found,
                "views_used": used,
                "rms_px": round(rms, 4),
                "fx_error_pct": error_pct(0, 0),
                "fy_error_pct": error_pct(1, 1),
                "cx_error_pct": error_pct(0, 2),
                "cy_error_pct": error_pct(1, 2),
                "k1": round(float(dist[0]), 4),
                "k1_true": float(CAMERA.dist[0]),
            }
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
