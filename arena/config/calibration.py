"""The one reader of camera calibration files, and the writer of Arena's own format.

Read as they are:
- OpenCV FileStorage YAML/XML (Arena's own): `camera_matrix`, `distortion_coefficients`,
  optionally `image_width`/`image_height` and `rms` (or OpenCV's `avg_reprojection_error`);
- seed 002's `picamera.yml`, FileStorage too: `matrix` (else `new_matrix`) with `distortion_coef`;
- seed 000's `calibration.npz` (`mtx`, `dist`; the tools' also hold `image_size`, `rms`);
- seed 001's `calibration_matrix.npy` with its `distortion_coefficients.npy` beside it.

`arena.toml` checks its calibration files with it, the cameras build their model from it and the
calibration tools read their own output back with it, so all three accept the same files. Pickled
objects are never loaded, and no file is read past MAX_FILE_BYTES.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from arena.model.intrinsics import matrix_problem

DIST_LENGTHS = (4, 5, 8, 12, 14)  # the distortion models OpenCV knows
# A calibration with per-view errors and extrinsics of hundreds of views is tens of kB.
MAX_FILE_BYTES = 4 * 1024 * 1024
# Seed 001 saved the distortion beside the matrix under this name.
NPY_DISTORTION_NAME = "distortion_coefficients.npy"


class CalibrationError(ValueError):
    """A calibration that is missing, unreadable or holds impossible values (from a file or, in
    `CameraModel`, from code)."""


@dataclass(frozen=True)
class CalibrationFile:
    """What a calibration file holds, checked: intrinsics, distortion, and size and RMS if stored."""

    path: Path
    matrix: np.ndarray  # 3x3, finite, fx and fy > 0, no skew, last row 0 0 1
    dist: np.ndarray  # flat, 4, 5, 8, 12 or 14 finite values
    size: tuple[int, int] | None  # (width, height) as stored; None: the frames will tell
    rms: float | None


def read_calibration(path: str | Path) -> CalibrationFile:
    """Read and check a calibration; CalibrationError names the file and the problem."""
    path = Path(path)
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _read_npz(path)
    if suffix == ".npy":
        return _read_npy_pair(path)
    return _read_storage(path)


def principal_point_problem(matrix: np.ndarray, width: int, height: int) -> str | None:
    """Why `matrix` cannot be the camera matrix of width x height images, or None.

    A real camera's principal point lies near the image centre (within a few per cent); one
    outside the middle half of the image belongs to another image size.
    """
    cx, cy = float(matrix[0, 2]) + 0.5, float(matrix[1, 2]) + 0.5
    if abs(cx - width / 2) > width / 4 or abs(cy - height / 2) > height / 4:
        return (
            f"has its principal point at ({cx - 0.5:.1f}, {cy - 0.5:.1f}), far from the centre "
            f"of {width}x{height} images"
        )
    return None


def write_calibration_yaml(
    path: Path,
    matrix: np.ndarray,
    dist: np.ndarray,
    size: tuple[int, int],
    rms: float | None = None,
) -> None:
    """Write Arena's own format (FileStorage YAML with the image size) to `path`."""
    storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_FORMAT_YAML)
    try:
        storage.write("image_width", int(size[0]))
        storage.write("image_height", int(size[1]))
        storage.write("camera_matrix", np.asarray(matrix, np.float64))
        storage.write("distortion_coefficients", np.asarray(dist, np.float64).reshape(1, -1))
        if rms is not None:
            storage.write("rms", float(rms))
    finally:
        storage.release()


def _fail(path: Path, reason: str) -> CalibrationError:
    """The error for `path`, worded as the config and the tools show it."""
    return CalibrationError(f"calibration file {path} {reason}")


def _check_file(path: Path) -> None:
    """The file exists and is small enough to be a calibration."""
    try:
        size = path.stat().st_size
    except OSError:
        raise _fail(path, "does not exist") from None
    if not path.is_file():
        raise _fail(path, "is not a file")
    if size > MAX_FILE_BYTES:
        raise _fail(path, f"is {size} bytes, more than a calibration ({MAX_FILE_BYTES})")


def _matrix(path: Path, raw: object, name: str = "camera_matrix") -> np.ndarray:
    """The camera matrix, or an error saying what is wrong with it."""
    if raw is None:
        raise _fail(path, f"has no {name}")
    try:
        matrix = np.asarray(raw, np.float64)
    except (TypeError, ValueError):
        raise _fail(path, f"has a {name} that is not numbers") from None
    problem = matrix_problem(matrix)
    if problem is not None:
        raise _fail(path, f"has a {name} {problem}")
    return matrix


def _dist(path: Path, raw: object, name: str = "distortion_coefficients") -> np.ndarray:
    """The flat distortion vector, or an error saying what is wrong with it."""
    if raw is None:
        raise _fail(path, f"has no {name}")
    try:
        dist = np.asarray(raw, np.float64).ravel()
    except (TypeError, ValueError):
        raise _fail(path, f"has {name} that are not numbers") from None
    if dist.size not in DIST_LENGTHS or not np.isfinite(dist).all():
        raise _fail(path, f"has {name} that are not 4, 5, 8, 12 or 14 finite numbers")
    return dist


def _size(path: Path, width: float, height: float) -> tuple[int, int]:
    """A stored image size, which must be positive whole pixels."""
    if not (0 < width <= 100_000 and 0 < height <= 100_000) or not (
        float(width).is_integer() and float(height).is_integer()
    ):
        raise _fail(path, f"has an impossible image size {width:g}x{height:g}")
    return int(width), int(height)


def _checked(
    path: Path,
    matrix: np.ndarray,
    dist: np.ndarray,
    size: tuple[int, int] | None,
    rms: float | None,
) -> CalibrationFile:
    """The file's values once they agree with each other."""
    if size is not None:
        problem = principal_point_problem(matrix, *size)
        if problem is not None:
            raise _fail(path, f"{problem}, its own stored size: not a camera matrix of that size")
    if rms is not None and not (math.isfinite(rms) and rms >= 0):
        rms = None  # an informative number only: a broken one is dropped, not trusted
    return CalibrationFile(path, matrix, dist, size, rms)


def _npy(path: Path) -> np.ndarray:
    """One .npy array, never unpickling."""
    try:
        array: np.ndarray = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as err:
        raise _fail(path, f"is not a readable .npy array ({err})") from None
    if not isinstance(array, np.ndarray):
        raise _fail(path, "is not a .npy array")
    return array


def _read_npy_pair(path: Path) -> CalibrationFile:
    """Seed 001: the matrix in `calibration_matrix.npy`, the distortion in
    `distortion_coefficients.npy` in the same folder (either of the two may be named)."""
    if path.name == NPY_DISTORTION_NAME:
        raise _fail(path, "holds the distortion only: name the camera matrix .npy beside it")
    dist_path = path.with_name(NPY_DISTORTION_NAME)
    if not dist_path.is_file():
        raise _fail(path, f"needs its {NPY_DISTORTION_NAME} beside it ({dist_path})")
    _check_file(dist_path)
    matrix = _matrix(path, _npy(path))
    dist = _dist(dist_path, _npy(dist_path))
    return _checked(path, matrix, dist, None, None)


def _npz_member(data: np.lib.npyio.NpzFile, path: Path, name: str) -> np.ndarray:
    """One member of an .npz, its decompressed size checked before it is read."""
    assert data.zip is not None  # open inside np.load's context
    info = data.zip.getinfo(f"{name}.npy")
    if info.file_size > MAX_FILE_BYTES:
        raise _fail(path, f"has a {name!r} array of {info.file_size} bytes")
    return data[name]


def _read_npz(path: Path) -> CalibrationFile:
    """The seeds' calibration.npz (`mtx`, `dist`) or the tools' (plus `image_size`, `rms`)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            for name in ("mtx", "dist"):
                if name not in data.files:
                    raise _fail(path, f"has no {name!r} array")
            matrix = _matrix(path, _npz_member(data, path, "mtx"), "mtx")
            dist = _dist(path, _npz_member(data, path, "dist"), "dist")
            key = next((k for k in ("image_size", "size") if k in data.files), None)
            size = None
            if key is not None:
                stored = np.asarray(_npz_member(data, path, key), np.float64)
                if stored.size != 2:
                    raise _fail(path, "has an image_size that is not (width, height)")
                size = _size(path, *(float(v) for v in stored.ravel()))
            rms = None
            if "rms" in data.files:
                stored = np.asarray(_npz_member(data, path, "rms"), np.float64)
                rms = float(stored.ravel()[0]) if stored.size == 1 else None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as err:
        if isinstance(err, CalibrationError):
            raise
        raise _fail(path, f"is not a readable .npz archive ({err})") from None
    return _checked(path, matrix, dist, size, rms)


def _node_values(node: cv2.FileNode) -> object:
    """A matrix node's array, or a nested sequence of numbers as a list (None when empty)."""
    if node.empty() or node.isNone():
        return None
    if node.isSeq():
        items = [node.at(i) for i in range(min(node.size(), 64))]
        return [_node_values(item) for item in items]
    if node.isInt() or node.isReal():
        return node.real()
    return node.mat()


def _read_storage(path: Path) -> CalibrationFile:
    """OpenCV FileStorage YAML/XML: Arena's own keys, or seed 002's picamera.yml keys."""
    try:
        storage = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    except (cv2.error, SystemError, UnicodeError):
        # OpenCV's bindings surface a parse error as SystemError wrapping cv2.error.
        raise _fail(path, "is not OpenCV FileStorage YAML") from None
    try:
        if not storage.isOpened():
            raise _fail(path, "is not OpenCV FileStorage YAML")
        if (
            storage.getNode("camera_matrix").empty()
            and not storage.getNode("distortion_coef").empty()
        ):
            # Seed 002's picamera.yml: the calibrated `matrix`, or `new_matrix` when that is all.
            name = "matrix" if not storage.getNode("matrix").empty() else "new_matrix"
            matrix = _matrix(path, _node_values(storage.getNode(name)), name)
            dist = _dist(path, _node_values(storage.getNode("distortion_coef")), "distortion_coef")
        else:
            matrix = _matrix(path, _node_values(storage.getNode("camera_matrix")))
            dist = _dist(path, _node_values(storage.getNode("distortion_coefficients")))
        width, height = storage.getNode("image_width"), storage.getNode("image_height")
        size = None
        if not width.empty() or not height.empty():
            if not all(n.isInt() or n.isReal() for n in (width, height)):
                raise _fail(path, "needs both image_width and image_height as numbers")
            size = _size(path, width.real(), height.real())
        rms_node = storage.getNode("rms")
        if rms_node.empty():
            rms_node = storage.getNode("avg_reprojection_error")
        rms = float(rms_node.real()) if rms_node.isInt() or rms_node.isReal() else None
    except (cv2.error, SystemError, TypeError) as err:
        raise _fail(path, f"holds unreadable values ({err})") from None
    finally:
        storage.release()
    return _checked(path, matrix, dist, size, rms)
