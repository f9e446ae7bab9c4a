"""Vector drawing helpers on fpdf2 pages: filled cell patterns, dashed cut lines, labels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .io import atomic_write
from .pages import Page


def new_pdf(title: str):
    """An empty fpdf2 document in millimetres with no automatic page breaks."""
    from fpdf import FPDF

    pdf = FPDF(unit="mm")
    pdf.set_auto_page_break(False)
    pdf.set_title(title)
    pdf.set_creator("arena calibrate")
    return pdf


def add_page(pdf, paper: Page) -> None:
    """Add a page with the exact paper size and orientation."""
    pdf.add_page(format=(paper.width_mm, paper.height_mm))


def fill_cells(pdf, black: np.ndarray, x: float, y: float, cell_mm: float) -> None:
    """Draw True cells of `black` (rows, cols) as black rectangles; runs merge to avoid seams."""
    pdf.set_fill_color(0, 0, 0)
    for row_index, row in enumerate(black):
        col = 0
        while col < len(row):
            if not row[col]:
                col += 1
                continue
            start = col
            while col < len(row) and row[col]:
                col += 1
            pdf.rect(
                x + start * cell_mm,
                y + row_index * cell_mm,
                (col - start) * cell_mm,
                cell_mm,
                style="F",
            )


def dashed_rect(pdf, x: float, y: float, w: float, h: float) -> None:
    """A thin grey dashed rectangle: where to cut."""
    pdf.set_draw_color(150, 150, 150)
    pdf.set_line_width(0.15)
    pdf.set_dash_pattern(dash=2.0, gap=1.5)
    pdf.rect(x, y, w, h, style="D")
    pdf.set_dash_pattern()


def label(pdf, x: float, y: float, text: str, size_pt: float = 7.0) -> None:
    """Small grey text with its baseline at (x, y)."""
    pdf.set_font("Helvetica", size=size_pt)
    pdf.set_text_color(90, 90, 90)
    pdf.text(x, y, text)


def save_pdf(pdf, path: Path) -> Path:
    """Write the PDF through a temporary name."""
    atomic_write(path, lambda temp: pdf.output(str(temp)))
    return path
