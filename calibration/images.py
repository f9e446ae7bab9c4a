"""Find the calibration images in a folder and check they share one size, before any detection."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

IMAGE_SUFFIXES = frozenset({".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff"})
# Files this toolkit writes next to the views; never treat them as views on a re-run.
OUTPUT_NAMES = frozenset({"preview_undistorted.jpg"})


class ImageFolderError(ValueError):
    """A folder that cannot be calibrated from (missing, empty, mixed sizes)."""


@dataclass(frozen=True)
class FolderScan:
    """The readable images of one folder, their common size and the files skipped."""

    images: tuple[Path, ...]
    size: tuple[int, int]
    unreadable: tuple[tuple[str, str], ...]


def image_size(path: Path) -> tuple[int, int]:
    """(width, height) from the file header; raise OSError/ValueError when unreadable."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as image:
            image.verify()
            return int(image.width), int(image.height)
    except UnidentifiedImageError as err:
        raise ValueError("not an image") from err
    except SyntaxError as err:  # Pillow reports corrupt headers as SyntaxError
        raise ValueError(f"corrupt image: {err}") from err


def scan_folder(folder: Path, pattern: str = "*") -> FolderScan:
    """List the images in `folder` matching `pattern` (sorted); skip unreadable, refuse mixed sizes."""
    if not folder.is_dir():
        raise ImageFolderError(f"{folder}: not a folder")
    candidates = sorted(
        p
        for p in folder.glob(pattern)
        if p.suffix.lower() in IMAGE_SUFFIXES and p.name not in OUTPUT_NAMES and p.is_file()
    )
    if not candidates:
        raise ImageFolderError(
            f"{folder}: no images matching {pattern!r} ({', '.join(sorted(IMAGE_SUFFIXES))})"
        )
    sizes: dict[Path, tuple[int, int]] = {}
    unreadable: list[tuple[str, str]] = []
    for path in candidates:
        try:
            sizes[path] = image_size(path)
        except (OSError, ValueError) as err:
            unreadable.append((path.name, str(err) or type(err).__name__))
    if not sizes:
        raise ImageFolderError(f"{folder}: none of the {len(candidates)} image files is readable")
    by_size: dict[tuple[int, int], list[str]] = {}
    for path, size in sizes.items():
        by_size.setdefault(size, []).append(path.name)
    if len(by_size) > 1:
        common = max(by_size, key=lambda s: len(by_size[s]))
        odd = [
            f"{name} ({w}x{h})"
            for (w, h), names in by_size.items()
            if (w, h) != common
            for name in names
        ]
        raise ImageFolderError(
            f"{folder}: mixed image sizes; most are {common[0]}x{common[1]} but "
            f"{', '.join(sorted(odd))} differ; calibrate one resolution per folder"
        )
    (size,) = by_size
    return FolderScan(tuple(sizes), size, tuple(unreadable))
