"""Paper sizes and packing tiles onto pages (pure layout arithmetic, millimetres)."""

from __future__ import annotations

from dataclasses import dataclass

PAGE_SIZES_MM: dict[str, tuple[float, float]] = {
    "A4": (210.0, 297.0),
    "A3": (297.0, 420.0),
    "LETTER": (215.9, 279.4),
}
# Most printers cannot print closer than ~4 mm to the edge.
PAGE_MARGIN_MM = 6.0


class PrintError(ValueError):
    """A printable that cannot be made as asked (bad ids, too large for the page, bad page)."""


@dataclass(frozen=True)
class Page:
    """A page in a fixed orientation: its name, size and printable margin."""

    name: str
    width_mm: float
    height_mm: float
    margin_mm: float = PAGE_MARGIN_MM

    @property
    def printable(self) -> tuple[float, float]:
        """Printable width and height inside the margins."""
        return self.width_mm - 2 * self.margin_mm, self.height_mm - 2 * self.margin_mm

    @property
    def landscape(self) -> Page:
        """The same paper turned sideways."""
        return Page(self.name, self.height_mm, self.width_mm, self.margin_mm)


def page(name: str) -> Page:
    """The portrait page called `name` (A4, A3, Letter; any case)."""
    key = name.strip().upper()
    if key not in PAGE_SIZES_MM:
        raise PrintError(f"unknown page {name!r}; use A4, A3 or Letter")
    width, height = PAGE_SIZES_MM[key]
    return Page(key if key != "LETTER" else "Letter", width, height)


@dataclass(frozen=True)
class Grid:
    """Tiles packed in a grid on one page orientation."""

    page: Page
    cols: int
    rows: int
    origin: tuple[float, float]  # top-left of the first tile, mm

    @property
    def per_page(self) -> int:
        """Tiles on one page."""
        return self.cols * self.rows


def pack_grid(paper: Page, tile_w: float, tile_h: float) -> Grid:
    """The grid that fits the most tiles; portrait or landscape, centred in the printable area."""
    best: Grid | None = None
    for candidate in (paper, paper.landscape):
        area_w, area_h = candidate.printable
        cols, rows = int(area_w // tile_w), int(area_h // tile_h)
        if cols * rows == 0:
            continue
        origin = (
            candidate.margin_mm + (area_w - cols * tile_w) / 2,
            candidate.margin_mm + (area_h - rows * tile_h) / 2,
        )
        grid = Grid(candidate, cols, rows, origin)
        if best is None or grid.per_page > best.per_page:
            best = grid
    if best is None:
        area_w, area_h = paper.printable
        raise PrintError(
            f"{tile_w:.1f} x {tile_h:.1f} mm (with quiet zone and label) does not fit "
            f"{paper.name} (printable {area_w:.0f} x {area_h:.0f} mm); "
            "use a larger --page or a smaller size"
        )
    return best


def tile_positions(grid: Grid, count: int, tile_w: float, tile_h: float):
    """(page index, x, y) of the top-left of each of `count` tiles, row by row."""
    for index in range(count):
        page_index, slot = divmod(index, grid.per_page)
        row, col = divmod(slot, grid.cols)
        yield page_index, grid.origin[0] + col * tile_w, grid.origin[1] + row * tile_h
