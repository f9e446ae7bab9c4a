"""Marker detection with cv2.aruco.ArucoDetector: reduced-scale search, full-resolution refinement.

The full-frame search runs on a half-size image; the corners it finds are refined with
`cornerSubPix` on the full-resolution image. Between full searches only small regions around the
previous frame's markers are searched (at full resolution). Only configured ids are kept; other
ids and ids seen twice in one frame are dropped and counted.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from arena.model.dictionaries import get_dictionary
from arena.vision.cells import CellReader
from arena.vision.edges import fit_edges, refine_by_edges
from arena.vision.mosaic import Mosaic

# OpenCV's CORNER_REFINE_APRILTAG corners minus this are in OpenCV's pixel-centre convention.
APRILTAG_OFFSET_PX = 0.5
SEARCH_WINDOW_PX = 13
SEARCH_MIN_PERIMETER_RATE = 0.02  # of the image's larger side
_SUBPIX_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 0.001)


@dataclass(frozen=True)
class Detection:
    """One marker: id and its 4 corners in full-resolution pixels (TL, TR, BR, BL)."""

    marker_id: int
    corners: np.ndarray  # (4, 2) float64

    @property
    def centre(self) -> np.ndarray:
        """Mean of the corners."""
        return self.corners.mean(axis=0)

    @property
    def side_px(self) -> float:
        """Mean side length in pixels."""
        return float(
            np.linalg.norm(self.corners - np.roll(self.corners, -1, axis=0), axis=1).mean()
        )


@dataclass(frozen=True)
class FilteredDetections:
    """Detections of configured ids, plus what was dropped and why."""

    markers: tuple[Detection, ...]
    seen: int
    ignored_ids: int
    duplicate_ids: int
    duplicated: frozenset[int] = frozenset()  # the configured ids seen more than once


def detector_parameters(
    refinement: int = cv2.aruco.CORNER_REFINE_NONE,
) -> cv2.aruco.DetectorParameters:
    """Detector parameters for overhead views (robot markers are 40–150 px across at 1080p)."""
    params = cv2.aruco.DetectorParameters()
    params.cornerRefinementMethod = refinement
    params.minMarkerPerimeterRate = SEARCH_MIN_PERIMETER_RATE
    # One adaptive-threshold window instead of OpenCV's three (3, 13, 23): the search runs on
    # the half-size frame where a robot marker's cell is ~6 px, and each window costs ~3 ms.
    params.adaptiveThreshWinSizeMin = SEARCH_WINDOW_PX
    params.adaptiveThreshWinSizeMax = SEARCH_WINDOW_PX
    params.adaptiveThreshWinSizeStep = 10
    return params


class MarkerDetector:
    """Finds markers of one dictionary; holds the detectors so they are built once."""

    def __init__(
        self, dictionary: str | cv2.aruco.Dictionary, *, subpix_window: int | None = None
    ) -> None:
        """Build the fast search detector and the careful (AprilTag-refined) one.

        `dictionary` is a name (see arena.model.dictionaries) or a ready Dictionary.
        """
        self.name = dictionary if isinstance(dictionary, str) else "a custom dictionary"
        if isinstance(dictionary, str):
            dictionary = get_dictionary(dictionary)
        self.dictionary = dictionary
        self._fast = cv2.aruco.ArucoDetector(self.dictionary, detector_parameters())
        self._careful = cv2.aruco.ArucoDetector(
            self.dictionary, detector_parameters(cv2.aruco.CORNER_REFINE_APRILTAG)
        )
        self._subpix_window = subpix_window
        self._cells = self.dictionary.markerSize + 2  # bits plus the one-cell black border
        self._mosaic = Mosaic()
        self._mosaic_params = detector_parameters()
        self._mosaic_detector = cv2.aruco.ArucoDetector(self.dictionary, self._mosaic_params)
        self._reader = CellReader(self.dictionary)

    def search(self, gray: np.ndarray, scale: float = 1.0) -> list[Detection]:
        """Search a whole image; corners are mapped to full resolution by `scale`."""
        corners, ids, _ = self._fast.detectMarkers(gray)
        return _to_detections(corners, ids, scale, (0.0, 0.0))

    def search_regions(
        self, gray: np.ndarray, regions: Iterable[tuple[int, int, int, int]]
    ) -> list[Detection]:
        """Search full-resolution regions (x0, y0, x1, y1); duplicates of one marker merged."""
        return _search_regions(self._fast, gray, regions, (0.0, 0.0))

    def search_mosaic(
        self,
        gray: np.ndarray,
        regions: list[tuple[int, int, int, int]],
        scale: float = 1.0,
        min_side_px: float = 0.0,
    ) -> list[Detection]:
        """Search `regions` of `gray` with one detector call on a mosaic of them; corners are
        mapped back to `gray` and then to full resolution by `scale`.

        Candidates with sides under `min_side_px` (in `gray`'s pixels) are skipped: the regions
        surround markers of known size, and OpenCV's minimum perimeter is relative to the image,
        which lets every speck of a small mosaic through (as slow as a whole-frame search).
        """
        if not regions:
            return []
        mosaic = self._mosaic.pack(gray, regions)
        rate = max(SEARCH_MIN_PERIMETER_RATE, 4.0 * min_side_px / max(mosaic.shape))
        if rate != self._mosaic_params.minMarkerPerimeterRate:
            self._mosaic_params.minMarkerPerimeterRate = rate
            self._mosaic_detector.setDetectorParameters(self._mosaic_params)
        corners, ids, _ = self._mosaic_detector.detectMarkers(mosaic)
        if ids is None:
            return []
        shift = (scale - 1.0) / 2.0
        quads = np.array(corners, np.float64).reshape(-1, 4, 2)
        mapped = self._mosaic.quads_to_source(quads)
        return [
            Detection(int(marker_id), local * scale + shift)
            for local, marker_id in zip(mapped, ids.reshape(-1).tolist(), strict=True)
            if local is not None
        ]

    def refine(self, gray: np.ndarray, detections: list[Detection]) -> list[Detection]:
        """Full-resolution refinement: line fits to the edges; cornerSubPix where they fail."""
        if not detections:
            return []
        quads = np.array([d.corners for d in detections])
        fitted, _ = self._fit_twice(gray, quads)
        unchanged = np.flatnonzero(np.all(fitted == quads, axis=(1, 2))).tolist()
        if unchanged:
            fallback = self.refine_subpix(gray, [detections[i] for i in unchanged])
            for i, det in zip(unchanged, fallback, strict=True):
                fitted[i] = det.corners
        return [Detection(d.marker_id, q) for d, q in zip(detections, fitted, strict=True)]

    def follow(
        self, gray: np.ndarray, expected: list[Detection]
    ) -> tuple[list[Detection], list[Detection]]:
        """Markers found again near where they are `expected`, without a search: each quad is
        fitted to the edges around it (the two passes of `refine`) and kept if its cells still
        read as its id. Returns those found and those to search for (as they were expected).

        A marker moves a fraction of a cell between frames; from where its motion puts it the
        first pass's profiles (0.7 cell either side) still cross its edges.
        """
        if not expected:
            return [], []
        ids = [d.marker_id for d in expected]
        fitted, good = self._fit_twice(gray, np.array([d.corners for d in expected]))
        good &= self._reader.reads_as(gray, fitted, ids)
        found = [Detection(i, q) for i, q, ok in zip(ids, fitted, good, strict=True) if ok]
        lost = [d for d, ok in zip(expected, good, strict=True) if not ok]
        return found, lost

    def _fit_twice(self, gray: np.ndarray, quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Edge fits in two passes, and per quad whether both fitted: the second samples
        profiles centred on the edges the first, coarser one found, so the black and white
        levels come from the flat parts on both sides."""
        centred, first = fit_edges(gray, quads, self._cells, samples=16)
        fitted, second = fit_edges(gray, centred, self._cells)
        both: np.ndarray = first & second
        return fitted, both

    def refine_subpix(self, gray: np.ndarray, detections: list[Detection]) -> list[Detection]:
        """Subpixel corner refinement on the full-resolution image (window from marker size)."""
        if not detections:
            return []
        h, w = gray.shape[:2]
        refined = []
        for det in detections:
            # A window of ~1/4 cell: large enough to average noise, small enough to stay on the
            # corner of the black border and not reach the inner bits.
            half = self._subpix_window or int(np.clip(det.side_px / self._cells * 0.45, 2, 8))
            pts = det.corners.astype(np.float32).reshape(-1, 1, 2)
            if (
                np.any(pts < half + 1)
                or np.any(pts[..., 0] > w - half - 2)
                or np.any(pts[..., 1] > h - half - 2)
            ):
                refined.append(det)
                continue
            cv2.cornerSubPix(gray, pts, (half, half), (-1, -1), _SUBPIX_CRITERIA)
            new = pts.reshape(4, 2).astype(np.float64)
            # Refinement that jumps more than a cell's fraction means it latched onto the wrong edge.
            if np.max(np.linalg.norm(new - det.corners, axis=1)) > max(2.0, 0.5 * half + 1):
                refined.append(det)
            else:
                refined.append(Detection(det.marker_id, new))
        return refined

    def detect_careful(
        self, gray: np.ndarray, regions: Iterable[tuple[int, int, int, int]] | None = None
    ) -> list[Detection]:
        """AprilTag-refined search, then line fits; for the world frame. Slow (~300 ms on a
        whole 1080p frame), so given `regions` only those are searched.

        OpenCV's AprilTag refinement returns corners in the AprilTag library's convention (the
        top-left pixel's centre at (0.5, 0.5)); measured on rendered frames they sit 0.45 px
        right of and below the true corners. They are shifted back by half a pixel into
        OpenCV's convention (pixel centres at integers), then line fits refine large markers.
        """
        shift = (-APRILTAG_OFFSET_PX, -APRILTAG_OFFSET_PX)
        if regions is None:
            corners, ids, _ = self._careful.detectMarkers(gray)
            found = _to_detections(corners, ids, 1.0, shift)
        else:
            found = _search_regions(self._careful, gray, regions, shift)
        if not found:
            return []
        quads = refine_by_edges(gray, np.array([d.corners for d in found]), self._cells)
        return [Detection(d.marker_id, q) for d, q in zip(found, quads, strict=True)]


def _search_regions(
    detector: cv2.aruco.ArucoDetector,
    gray: np.ndarray,
    regions: Iterable[tuple[int, int, int, int]],
    shift: tuple[float, float],
) -> list[Detection]:
    """Run `detector` on each region; one detection per marker where regions overlap."""
    found: list[Detection] = []
    for x0, y0, x1, y1 in regions:
        corners, ids, _ = detector.detectMarkers(gray[y0:y1, x0:x1])
        for det in _to_detections(corners, ids, 1.0, (x0 + shift[0], y0 + shift[1])):
            if not any(
                d.marker_id == det.marker_id
                and np.linalg.norm(d.centre - det.centre) < 0.25 * det.side_px
                for d in found
            ):
                found.append(det)
    return found


def _to_detections(
    corners: Sequence[Any], ids: np.ndarray | None, scale: float, offset: tuple[float, float]
) -> list[Detection]:
    """OpenCV's output as Detections in full-resolution coordinates."""
    if ids is None or len(ids) == 0:
        return []
    # Pixel i of an image reduced by `scale` covers full pixels scale*i .. scale*(i+1)-1.
    shift = (scale - 1.0) / 2.0
    out = []
    for quad, marker_id in zip(corners, ids.reshape(-1), strict=True):
        pts = quad.reshape(4, 2).astype(np.float64) * scale + shift + np.asarray(offset)
        out.append(Detection(int(marker_id), pts))
    return out


def filter_configured(detections: list[Detection], wanted: frozenset[int]) -> FilteredDetections:
    """Keep configured ids seen exactly once; count the unknown and the duplicated ones."""
    counts = Counter(d.marker_id for d in detections)
    kept = tuple(d for d in detections if d.marker_id in wanted and counts[d.marker_id] == 1)
    ignored = sum(1 for d in detections if d.marker_id not in wanted)
    duplicated = frozenset(m for m, n in counts.items() if m in wanted and n > 1)
    duplicates = sum(counts[m] for m in duplicated)
    return FilteredDetections(kept, len(detections), ignored, duplicates, duplicated)


def regions_around(
    detections: Iterable[Detection], shape: tuple[int, int], margin: float = 0.9
) -> list[tuple[int, int, int, int]]:
    """Search regions around markers: each quad's box grown by `margin` x its side."""
    quads = [d.corners for d in detections]
    if not quads:
        return []
    h, w = shape[:2]
    corners = np.array(quads)  # (M, 4, 2), all at once: this runs for every frame
    grow = margin * side_lengths(corners) + 8
    low = corners.min(axis=1) - grow[:, None]
    high = corners.max(axis=1) + grow[:, None]
    regions = []
    for (x0, y0), (x1, y1) in zip(low.tolist(), high.tolist(), strict=True):
        regions.append((max(int(x0), 0), max(int(y0), 0), min(int(x1) + 1, w), min(int(y1) + 1, h)))
    return [r for r in regions if r[2] - r[0] > 16 and r[3] - r[1] > 16]


def side_lengths(corners: np.ndarray) -> np.ndarray:
    """Mean side length in pixels of each of (M, 4, 2) quads (what Detection.side_px is)."""
    sides = np.linalg.norm(corners - corners[:, [1, 2, 3, 0]], axis=2)
    mean: np.ndarray = sides.mean(axis=1)
    return mean
