"""Mission files a probe sends: real workbooks made by openpyxl, then one part rewritten."""

from __future__ import annotations

import io
import zipfile

from openpyxl import Workbook

SHEET = "xl/worksheets/sheet1.xml"
BOOK = "xl/workbook.xml"

BILLION_LAUGHS = (
    b'<?xml version="1.0"?>\n<!DOCTYPE lolz [\n<!ENTITY lol "lol">\n'
    + b"".join(
        f'<!ENTITY lol{i} "{("&lol" + (str(i - 1) if i > 1 else "") + ";") * 10}">\n'.encode()
        for i in range(1, 10)
    )
    + b']>\n<workbook xmlns="http://schemas.openxmlformats.org/spreadsheetml/2006/main">'
    b"<sheets><sheet name='&lol9;' sheetId='1'/></sheets></workbook>"
)


def xlsx(rows: list[list[object]]) -> bytes:
    """A real workbook whose first sheet holds `rows`."""
    book = Workbook()
    sheet = book.active
    for row in rows:
        sheet.append(row)
    out = io.BytesIO()
    book.save(out)
    return out.getvalue()


def rewrite(workbook: bytes, part: str, text: bytes) -> bytes:
    """`workbook` with the zip member `part` replaced by `text` (deflated)."""
    out = io.BytesIO()
    with (
        zipfile.ZipFile(io.BytesIO(workbook)) as source,
        zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as target,
    ):
        for item in source.infolist():
            data = text if item.filename == part else source.read(item.filename)
            target.writestr(item.filename, data)
    return out.getvalue()


GOOD_ROWS: list[list[object]] = [["agent", "x", "y"], [1, 0.1, 0.2], [2, 0.3, 0.4]]


def declaring(ref: str) -> bytes:
    """A small valid workbook whose sheet declares `<dimension ref=ref>` and has one empty cell
    at its far corner (the probe's bomb: "A1:XFD100000", a few kB, that openpyxl would walk cell
    by cell: every row up to the corner's, each as wide as the dimension)."""
    book = xlsx(GOOD_ROWS)
    with zipfile.ZipFile(io.BytesIO(book)) as archive:
        sheet = archive.read(SHEET)
    start = sheet.index(b'<dimension ref="') + len(b'<dimension ref="')
    end = sheet.index(b'"', start)
    sheet = sheet[:start] + ref.encode() + sheet[end:]
    corner = ref.split(":")[-1]
    row = "".join(c for c in corner if c.isdigit())
    close = sheet.index(b"</sheetData>")
    far = f'<row r="{row}"><c r="{corner}" t="inlineStr"><is><t> </t></is></c></row>'.encode()
    return rewrite(book, SHEET, sheet[:close] + far + sheet[close:])


def not_xml_workbook() -> bytes:
    """A workbook whose workbook.xml is not XML."""
    return rewrite(xlsx(GOOD_ROWS), BOOK, b"this is <not xml")


def laughing_workbook() -> bytes:
    """A workbook whose workbook.xml is a billion-laughs DOCTYPE."""
    return rewrite(xlsx(GOOD_ROWS), BOOK, BILLION_LAUGHS)


def zip_bomb(unzipped: int = 200 * 1024 * 1024) -> bytes:
    """A workbook whose sheet inflates to `unzipped` bytes (of spaces: it compresses 1000:1)."""
    book = xlsx(GOOD_ROWS)
    with zipfile.ZipFile(io.BytesIO(book)) as archive:
        sheet = archive.read(SHEET)
    close = sheet.index(b"</worksheet>")
    padding = b" " * (unzipped - len(sheet))
    out = io.BytesIO()
    with (
        zipfile.ZipFile(io.BytesIO(book)) as source,
        zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as target,
    ):
        for item in source.infolist():
            if item.filename == SHEET:
                with target.open(SHEET, "w", force_zip64=True) as member:
                    member.write(sheet[:close])
                    member.write(padding)
                    member.write(sheet[close:])
            else:
                target.writestr(item.filename, source.read(item.filename))
    return out.getvalue()


def long_csv(size: int, agents: tuple[str, ...] = ("1", "2")) -> bytes:
    """A valid timed CSV mission of about `size` bytes, its points shared by `agents` (at most
    10,000 each: wide numbers make up the size)."""
    rows = [b"agent,x,y,t"]
    total = len(rows[0])
    n = 0
    digits = "0123456789" * 4
    while total < size:
        agent = agents[n % len(agents)]
        t = n // len(agents)
        row = f"{agent},0.{digits}{t % 10},0.{digits}{t % 7},{t}.{digits}".encode()
        rows.append(row)
        total += len(row) + 1
        n += 1
    return b"\n".join(rows) + b"\n"
