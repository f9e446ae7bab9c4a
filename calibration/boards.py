"""Calibration board specs: parse `chessboard:9x6:25mm` / `charuco:5x7:40mm:20mm:DICT_6X6_250`."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from arena.model.dictionaries import dictionary_size, get_dictionary

_UNITS_M = {"mm": 0.001, "cm": 0.01, "m": 1.0}
_LENGTH = re.compile(r"^(\d+(?:\.\d+)?)(mm|cm|m)$")
_GRID = re.compile(r"^(\d+)x(\d+)$")


class BoardSpecError(ValueError):
    """A board spec that does not parse or describes an impossible board."""


@dataclass(frozen=True)
class ChessboardSpec:
    """A chessboard counted in inner corners (OpenCV's pattern size), squares in metres."""

    cols: int
    rows: int
    square_m: float

    @property
    def squares(self) -> tuple[int, int]:
        """Number of printed squares along x and y."""
        return self.cols + 1, self.rows + 1

    @property
    def corner_count(self) -> int:
        """Number of inner corners a full detection finds."""
        return self.cols * self.rows

    def object_points(self) -> np.ndarray:
        """Inner corner positions (N, 3) in metres, x along the row of `cols` corners, z = 0."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2)
        points = np.zeros((self.corner_count, 3), np.float32)
        points[:, :2] = grid * self.square_m
        return points

    def describe(self) -> str:
        """The canonical spec string."""
        return f"chessboard:{self.cols}x{self.rows}:{_mm(self.square_m)}"


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board counted in squares, with its marker dictionary."""

    squares_x: int
    squares_y: int
    square_m: float
    marker_m: float
    dictionary: str
    legacy: bool = False

    @property
    def squares(self) -> tuple[int, int]:
        """Number of printed squares along x and y."""
        return self.squares_x, self.squares_y

    @property
    def corner_count(self) -> int:
        """Number of inner ChArUco corners a full detection finds."""
        return (self.squares_x - 1) * (self.squares_y - 1)

    def cv_board(self):
        """The OpenCV CharucoBoard for this spec."""
        import cv2

        board = cv2.aruco.CharucoBoard(
            (self.squares_x, self.squares_y),
            self.square_m,
            self.marker_m,
            get_dictionary(self.dictionary),
        )
        board.setLegacyPattern(self.legacy)
        return board

    def describe(self) -> str:
        """The canonical spec string."""
        legacy = ":legacy" if self.legacy else ""
        return (
            f"charuco:{self.squares_x}x{self.squares_y}:{_mm(self.square_m)}:"
            f"{_mm(self.marker_m)}:{self.dictionary}{legacy}"
        )


BoardSpec = ChessboardSpec | CharucoSpec


def _mm(metres: float) -> str:
    """A length as millimetres, without a trailing `.0`."""
    return f"{round(metres * 1000, 4):g}mm"


def _length(text: str, what: str, spec: str) -> float:
    """Parse `25mm`/`2.5cm`/`0.025m` into metres."""
    match = _LENGTH.match(text.strip().lower())
    if not match:
        raise BoardSpecError(f"board {spec!r}: {what} {text!r} is not a length like 25mm")
    value = float(match.group(1)) * _UNITS_M[match.group(2)]
    if value <= 0:
        raise BoardSpecError(f"board {spec!r}: {what} must be positive")
    return value


def _grid(text: str, spec: str, minimum: int) -> tuple[int, int]:
    """Parse `9x6` into two integers of at least `minimum`."""
    match = _GRID.match(text.strip().lower())
    if not match:
        raise BoardSpecError(f"board {spec!r}: size {text!r} is not like 9x6")
    cols, rows = int(match.group(1)), int(match.group(2))
    if cols < minimum or rows < minimum:
        raise BoardSpecError(f"board {spec!r}: size {text!r} needs at least {minimum} each way")
    return cols, rows


def parse_board(spec: str) -> BoardSpec:
    """Parse a board spec string; raise BoardSpecError with the reason."""
    parts = spec.strip().split(":")
    kind = parts[0].lower()
    if kind == "chessboard":
        if len(parts) != 3:
            raise BoardSpecError(
                f"board {spec!r}: expected chessboard:COLSxROWS:SQUARE (inner corners), "
                "e.g. chessboard:9x6:25mm"
            )
        cols, rows = _grid(parts[1], spec, 2)
        return ChessboardSpec(cols, rows, _length(parts[2], "square size", spec))
    if kind == "charuco":
        legacy = len(parts) == 6 and parts[5].lower() == "legacy"
        if len(parts) != 5 and not legacy:
            raise BoardSpecError(
                f"board {spec!r}: expected charuco:SXxSY:SQUARE:MARKER:DICT[:legacy] (squares), "
                "e.g. charuco:5x7:40mm:20mm:DICT_6X6_250"
            )
        squares_x, squares_y = _grid(parts[1], spec, 2)
        square = _length(parts[2], "square size", spec)
        marker = _length(parts[3], "marker size", spec)
        if marker >= square:
            raise BoardSpecError(f"board {spec!r}: marker size must be smaller than the square")
        dictionary = parts[4].strip()
        try:
            capacity = dictionary_size(dictionary)
        except KeyError as err:
            raise BoardSpecError(f"board {spec!r}: {err.args[0]}") from None
        needed = (squares_x * squares_y) // 2
        if needed > capacity:
            raise BoardSpecError(
                f"board {spec!r}: needs {needed} markers but {dictionary} has only {capacity}"
            )
        return CharucoSpec(squares_x, squares_y, square, marker, dictionary, legacy)
    raise BoardSpecError(f"board {spec!r}: kind must be chessboard or charuco")
