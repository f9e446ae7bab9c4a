"""A finished run's record on disk: the JSON (planned vs driven, errors) and, for a drawing, an
image of the planned strokes under the driven pen-down path."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

IMAGE_WIDTH_PX = 1000
MARGIN_PX = 20
# BGR, as OpenCV draws.
PLANNED = (160, 160, 160)  # grey: the strokes
TRAVEL = (235, 225, 225)  # light: pen-up travel between strokes
DRIVEN = (30, 30, 200)  # red: where the pen was down


def save_record(folder: Path, name: str, record: dict[str, Any]) -> tuple[Path, Path | None]:
    """Write `<name>.json` (and `<name>.png` for a drawing) atomically; returns their paths."""
    folder.mkdir(parents=True, exist_ok=True)
    json_path = folder / f"{name}.json"
    _atomic_write(json_path, json.dumps(record, separators=(",", ":")).encode())
    image_path = None
    if record.get("kind") == "drawing":
        image_path = folder / f"{name}.png"
        ok, png = cv2.imencode(".png", draw_record(record))
        if not ok:
            raise OSError(f"could not encode {image_path.name}")
        _atomic_write(image_path, png.tobytes())
    return json_path, image_path


def draw_record(record: dict[str, Any]) -> npt.NDArray[np.uint8]:
    """Planned strokes in grey (travel thin and light) and the driven pen-down path in red, as a
    BGR image."""
    planned = [
        (job["points"], job["pen_down"])
        for robot in record["robots"].values()
        for job in robot["planned"]
    ]
    driven = [robot["driven"] for robot in record["robots"].values()]
    xs = [p[0] for points, _ in planned for p in points] + [s[1] for d in driven for s in d]
    ys = [p[1] for points, _ in planned for p in points] + [s[2] for d in driven for s in d]
    if not xs:
        xs, ys = [0.0, 1.0], [0.0, 1.0]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    span = max(x1 - x0, y1 - y0, 1e-3)
    scale = (IMAGE_WIDTH_PX - 2 * MARGIN_PX) / span
    height = int((y1 - y0) * scale) + 2 * MARGIN_PX

    def px(x: float, y: float) -> tuple[float, float]:
        """World metres to image pixels (y up)."""
        return MARGIN_PX + (x - x0) * scale, height - MARGIN_PX - (y - y0) * scale

    image = np.full((height, IMAGE_WIDTH_PX, 3), 255, np.uint8)

    def line(points: list[tuple[float, float]], colour: tuple[int, int, int], width: int) -> None:
        """One antialiased polyline through pixel points."""
        if len(points) > 1:
            pixels = np.round(np.array(points)).astype(np.int32)
            cv2.polylines(image, [pixels], False, colour, width, cv2.LINE_AA)

    for points, down in planned:
        line([px(x, y) for x, y in points], PLANNED if down else TRAVEL, 5 if down else 1)
    for samples in driven:
        for run in _pen_down_runs(samples, px):
            line(run, DRIVEN, 2)
    caption = "planned (grey) vs driven with the pen down (red)"
    cv2.putText(
        image, caption, (MARGIN_PX, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA
    )
    return image


def _pen_down_runs(
    samples: list[Any], px: Callable[[float, float], tuple[float, float]]
) -> list[list[tuple[float, float]]]:
    """The driven samples (t, x, y, pen down) as pixel lines, one per pen-down stretch."""
    runs: list[list[tuple[float, float]]] = []
    run: list[tuple[float, float]] = []
    for _t, x, y, down in samples:
        if down:
            run.append(px(x, y))
        elif run:
            if len(run) > 1:
                runs.append(run)
            run = []
    if len(run) > 1:
        runs.append(run)
    return runs


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
