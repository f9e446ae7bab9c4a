"""Print-ready markers and calibration boards: vector PDFs at exact physical scale, marker PNGs."""

from __future__ import annotations

import io
import re
from pathlib import Path

import cv2
import numpy as np

from arena.model.dictionaries import dictionary_size, get_dictionary

from .boards import BoardSpec, CharucoSpec
from .io import atomic_write_bytes
from .pages import Page, PrintError, pack_grid, page, tile_positions
from .pdfdraw import add_page, dashed_rect, fill_cells, label, new_pdf, save_pdf

__all__ = ["PrintError", "board_cells", "marker_cells", "parse_ids", "write_board", "write_markers"]

LABEL_MM = 6.0
PNG_DPI = 300
_IDS = re.compile(r"^\d+(-\d+)?$")


def parse_ids(text: str) -> list[int]:
    """`10-13` or `1,4,7-9` -> sorted unique ids."""
    ids: set[int] = set()
    for part in text.replace(" ", "").split(","):
        if not _IDS.match(part):
            raise PrintError(f"ids {text!r}: {part!r} is not an id or a range like 10-13")
        first, _, last = part.partition("-")
        low, high = int(first), int(last or first)
        if high < low:
            raise PrintError(f"ids {text!r}: range {part!r} runs backwards")
        ids.update(range(low, high + 1))
    return sorted(ids)


def marker_cells(dictionary: str, marker_id: int) -> np.ndarray:
    """Black cells (True) of one marker including its one-cell black border."""
    try:
        size = dictionary_size(dictionary)
    except KeyError as err:
        raise PrintError(err.args[0]) from None
    if not 0 <= marker_id < size:
        raise PrintError(f"id {marker_id} is outside {dictionary} (ids 0..{size - 1})")
    book = get_dictionary(dictionary)
    cells = book.markerSize + 2
    image = cv2.aruco.generateImageMarker(book, marker_id, cells, borderBits=1)
    return image < 128


def _marker_png(cells: np.ndarray, size_mm: float, quiet_cells: int) -> bytes:
    """PNG bytes of a marker with a white quiet zone, pixel size and DPI for `size_mm`."""
    from PIL import Image

    cell_px = max(1, round(size_mm / 25.4 * PNG_DPI / len(cells)))
    image = np.where(cells, 0, 255).astype(np.uint8)
    image = np.pad(image, quiet_cells, constant_values=255)
    image = np.kron(image, np.ones((cell_px, cell_px), np.uint8))
    dpi = len(cells) * cell_px / (size_mm / 25.4)
    buffer = io.BytesIO()
    Image.fromarray(image).save(buffer, format="PNG", dpi=(dpi, dpi))
    return buffer.getvalue()


def write_markers(
    dictionary: str, ids: list[int], size_mm: float, page_name: str, out_dir: Path
) -> list[Path]:
    """One PNG per marker plus a PDF packed with as many markers per page as fit."""
    if size_mm <= 0:
        raise PrintError("--size-mm must be positive")
    if not ids:
        raise PrintError("no ids given")
    all_cells = [marker_cells(dictionary, i) for i in ids]  # validates every id first
    cell_mm = size_mm / len(all_cells[0])
    quiet_mm = max(cell_mm, 3.0)  # at least one module of white, as ArUco detection needs
    tile_w = size_mm + 2 * quiet_mm
    tile_h = tile_w + LABEL_MM
    grid = pack_grid(page(page_name), tile_w, tile_h)
    pdf = new_pdf(f"{dictionary} markers {ids[0]}..{ids[-1]}, {size_mm:g} mm")
    current = -1
    for marker_id, cells, (page_index, x, y) in zip(
        ids, all_cells, tile_positions(grid, len(ids), tile_w, tile_h), strict=True
    ):
        if page_index != current:
            add_page(pdf, grid.page)
            current = page_index
        dashed_rect(pdf, x, y, tile_w, tile_h)
        fill_cells(pdf, cells, x + quiet_mm, y + quiet_mm, cell_mm)
        label(
            pdf,
            x + quiet_mm,
            y + tile_w + LABEL_MM / 2,
            f"{dictionary}  id {marker_id}  {size_mm:g} mm",
        )
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    quiet_cells = max(1, round(quiet_mm / cell_mm))
    for marker_id, cells in zip(ids, all_cells, strict=True):
        path = out_dir / f"{dictionary}_{marker_id}.png"
        atomic_write_bytes(path, _marker_png(cells, size_mm, quiet_cells))
        written.append(path)
    span = f"{ids[0]}-{ids[-1]}" if len(ids) > 1 else f"{ids[0]}"
    name = f"markers_{dictionary}_{span}_{size_mm:g}mm_{grid.page.name}.pdf"
    written.append(save_pdf(pdf, out_dir / name))
    return written


def board_cells(spec: BoardSpec) -> tuple[np.ndarray, float]:
    """The whole board as black cells (True) and the cell size in mm.

    A chessboard cell is a square; a ChArUco cell is one marker module, so squares and
    marker bits share one grid (the square must be a whole number of modules).
    """
    squares_x, squares_y = spec.squares
    checker = np.indices((squares_y, squares_x)).sum(axis=0) % 2 == 0
    if not isinstance(spec, CharucoSpec):
        return checker, spec.square_m * 1000
    return _charuco_cells(spec), _charuco_module_mm(spec)


def _charuco_module_mm(spec: CharucoSpec) -> float:
    """Module size: the marker cell, refined so that squares and margins are whole modules."""
    book = get_dictionary(spec.dictionary)
    module = spec.marker_m / (book.markerSize + 2)
    per_square = spec.square_m / module
    margin = (spec.square_m - spec.marker_m) / 2 / module
    if abs(per_square - round(per_square)) > 1e-6 or abs(margin - round(margin)) > 1e-6:
        raise PrintError(
            f"board {spec.describe()}: square and marker must be whole marker modules apart "
            f"({module * 1000:.3f} mm); e.g. square 40mm with marker 20mm for 6x6 markers"
        )
    return module * 1000


def _charuco_cells(spec: CharucoSpec) -> np.ndarray:
    """Module grid of a ChArUco board from OpenCV's own board geometry."""
    board = spec.cv_board()
    module_m = _charuco_module_mm(spec) / 1000
    per_square = round(spec.square_m / module_m)
    squares_x, squares_y = spec.squares
    black = np.zeros((squares_y * per_square, squares_x * per_square), bool)
    with_marker = np.zeros((squares_y, squares_x), bool)
    book = get_dictionary(spec.dictionary)
    for corners, marker_id in zip(board.getObjPoints(), board.getIds().ravel(), strict=True):
        top_left = np.asarray(corners)[:, :2].min(axis=0)
        col, row = np.round(top_left / module_m).astype(int)
        with_marker[int(top_left[1] // spec.square_m), int(top_left[0] // spec.square_m)] = True
        cells = (
            cv2.aruco.generateImageMarker(book, int(marker_id), book.markerSize + 2, borderBits=1)
            < 128
        )
        black[row : row + len(cells), col : col + len(cells)] = cells
    for row, col in zip(*np.nonzero(~with_marker), strict=True):
        black[
            row * per_square : (row + 1) * per_square, col * per_square : (col + 1) * per_square
        ] = True
    return black


def write_board(spec: BoardSpec, page_name: str, out_dir: Path) -> Path:
    """A one-page PDF with the board at exact scale, centred, with quiet zone and cut line."""
    cells, cell_mm = board_cells(spec)
    board_w, board_h = cells.shape[1] * cell_mm, cells.shape[0] * cell_mm
    paper = page(page_name)
    quiet_mm = min(spec.square_m * 1000, 10.0)
    fits: list[tuple[Page, float]] = []
    for candidate in (paper, paper.landscape):
        area_w, area_h = candidate.printable
        room = min(area_w - board_w, area_h - board_h) / 2
        if room >= 2.0:  # at least 2 mm of white beyond the outer squares
            fits.append((candidate, min(quiet_mm, room)))
    if not fits:
        area_w, area_h = paper.printable
        raise PrintError(
            f"board {spec.describe()} is {board_w:.0f} x {board_h:.0f} mm and does not fit "
            f"{paper.name} (printable {area_w:.0f} x {area_h:.0f} mm); use a larger --page"
        )
    chosen, quiet = max(fits, key=lambda f: f[1])
    x = (chosen.width_mm - board_w) / 2
    y = (chosen.height_mm - board_h) / 2
    pdf = new_pdf(f"calibration board {spec.describe()}")
    add_page(pdf, chosen)
    dashed_rect(pdf, x - quiet, y - quiet, board_w + 2 * quiet, board_h + 2 * quiet)
    fill_cells(pdf, cells, x, y, cell_mm)
    label(
        pdf,
        chosen.margin_mm,
        chosen.height_mm - chosen.margin_mm / 2,
        f"{spec.describe()}  {board_w:g} x {board_h:g} mm  print at 100 % (no fit to page)",
    )
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", spec.describe()) + f"_{chosen.name}.pdf"
    out_dir.mkdir(parents=True, exist_ok=True)
    return save_pdf(pdf, out_dir / name)
