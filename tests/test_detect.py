"""Marker detection: id filtering, reduced-scale search, region search and corner refinement."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from arena.model.dictionaries import (
    ARENA_3X3_32,
    dictionary_problem,
    generated_shape,
    get_dictionary,
)
from arena.vision.detect import Detection, MarkerDetector, filter_configured, regions_around
from arena.vision.edges import refine_by_edges

CELL = 14  # px per marker cell in the synthetic images


def _paste(image: np.ndarray, dictionary: str, marker_id: int, x: int, y: int) -> np.ndarray:
    """Paste an upright marker with its top-left at (x, y); return its exact corners."""
    cells = get_dictionary(dictionary).markerSize + 2
    tile = cv2.aruco.generateImageMarker(get_dictionary(dictionary), marker_id, cells * CELL)
    n = tile.shape[0]
    image[y : y + n, x : x + n] = tile
    # Pixel centres are integers, so the black square spans [x - 0.5, x + n - 0.5].
    return np.array([[x, y], [x + n, y], [x + n, y + n], [x, y + n]], float) - 0.5


def _warped_marker(noise: float, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A perspective-warped marker (tile coarser than the image, so bilinear is exact) + noise."""
    cells = 6
    tile = cv2.aruco.generateImageMarker(get_dictionary("DICT_4X4_50"), 7, cells * 8)
    tile = cv2.copyMakeBorder(tile, 8, 8, 8, 8, cv2.BORDER_CONSTANT, value=255)
    n = tile.shape[0]
    # Tile pixel centres u -> destination; the square's outer corners are at tile 7.5 and n-8.5.
    src = np.array([[-0.5, -0.5], [n - 0.5, -0.5], [n - 0.5, n - 0.5], [-0.5, n - 0.5]], np.float32)
    dst = np.array([[400.3, 300.8], [490.6, 305.1], [486.2, 392.7], [396.9, 388.4]], np.float32)
    hom = cv2.getPerspectiveTransform(src, dst)
    image = np.full((700, 900), 170, np.uint8)
    cv2.warpPerspective(
        tile, hom, (900, 700), dst=image, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT
    )
    corners = np.array([[7.5, 7.5], [n - 8.5, 7.5], [n - 8.5, n - 8.5], [7.5, n - 8.5]])
    truth = cv2.perspectiveTransform(corners.reshape(-1, 1, 2), hom).reshape(4, 2)
    rng = np.random.default_rng(seed)
    noisy = np.clip(
        cv2.GaussianBlur(image.astype(np.float32), (0, 0), 0.8) + rng.normal(0, noise, image.shape),
        0,
        255,
    ).astype(np.uint8)
    return noisy, truth


def test_only_configured_ids_count() -> None:
    """Unknown ids are dropped and counted; configured ones are kept with their corners."""
    image = np.full((600, 800), 255, np.uint8)
    truth = {
        mid: _paste(image, "DICT_4X4_1000", mid, 60 + 200 * k, 100)
        for k, mid in enumerate((11, 12, 99))
    }
    detector = MarkerDetector("DICT_4X4_1000")
    found = filter_configured(detector.search(image), frozenset({11, 12, 10}))
    assert sorted(d.marker_id for d in found.markers) == [11, 12]
    assert found.seen == 3 and found.ignored_ids == 1 and found.duplicate_ids == 0
    for det in found.markers:
        assert np.abs(det.corners - truth[det.marker_id]).max() < 1.0


def test_an_id_seen_twice_is_dropped_both_times() -> None:
    """The same configured id at two places: neither copy is trusted, both are counted."""
    image = np.full((600, 800), 255, np.uint8)
    _paste(image, "DICT_4X4_1000", 11, 60, 100)
    _paste(image, "DICT_4X4_1000", 11, 400, 300)
    _paste(image, "DICT_4X4_1000", 12, 400, 60)
    found = filter_configured(MarkerDetector("DICT_4X4_1000").search(image), frozenset({11, 12}))
    assert [d.marker_id for d in found.markers] == [12]
    assert found.duplicate_ids == 2 and found.ignored_ids == 0


def test_reduced_scale_search_maps_corners_to_full_resolution() -> None:
    """Corners found on the half-size image land on the full-size corners after refinement."""
    image = np.full((720, 1280), 255, np.uint8)
    truth = _paste(image, "DICT_4X4_1000", 21, 301, 203)
    image = cv2.GaussianBlur(image, (0, 0), 0.7)
    detector = MarkerDetector("DICT_4X4_1000")
    half = cv2.resize(image, (640, 360), interpolation=cv2.INTER_AREA)
    coarse = detector.search(half, 2.0)
    assert [d.marker_id for d in coarse] == [21]
    assert np.abs(coarse[0].corners - truth).max() < 2.5  # one half-size pixel, about
    refined = detector.refine(image, coarse)
    assert np.abs(refined[0].corners - truth).max() < 0.05


def test_edge_fits_beat_corner_subpix_on_a_noisy_perspective_marker() -> None:
    """Line fits to the edges: < 0.1 px on a noisy warped marker, better than cornerSubPix."""
    image, truth = _warped_marker(noise=6.0)
    detector = MarkerDetector("DICT_4X4_50")
    raw = detector.search(image)
    assert [d.marker_id for d in raw] == [7]
    subpix = detector.refine_subpix(image, raw)[0].corners
    edges = refine_by_edges(image, raw[0].corners[None], 6)[0]
    err_edges = np.linalg.norm(edges - truth, axis=1).max()
    err_subpix = np.linalg.norm(subpix - truth, axis=1).max()
    assert err_edges < 0.1
    assert err_edges < err_subpix


def test_edge_fit_keeps_small_markers_unchanged() -> None:
    """Cells under MIN_CELL_PX are left to cornerSubPix (the profile would be too short)."""
    quad = np.array([[[10.0, 10.0], [30.0, 10.0], [30.0, 30.0], [10.0, 30.0]]])
    image = np.full((60, 60), 255, np.uint8)
    np.testing.assert_array_equal(refine_by_edges(image, quad, 6), quad)


def test_region_search_finds_markers_and_merges_overlaps() -> None:
    """Two overlapping regions over one marker give one detection, at full-res coordinates."""
    image = np.full((600, 800), 255, np.uint8)
    truth = _paste(image, "DICT_4X4_1000", 11, 300, 200)
    _paste(image, "DICT_4X4_1000", 12, 600, 400)
    detector = MarkerDetector("DICT_4X4_1000")
    previous = [Detection(11, truth + 3.0)]
    regions = regions_around(previous, image.shape) * 2
    found = detector.search_regions(image, regions)
    assert [d.marker_id for d in found] == [11]
    assert np.abs(found[0].corners - truth).max() < 1.0


def test_custom_3x3_dictionary_markers_are_found() -> None:
    """ARENA_3X3_32 markers (Arena's earlier 3x3 set, kept for the markers printed from it) are
    detected by id."""
    image = np.full((500, 900), 255, np.uint8)
    for k, mid in enumerate((0, 5, 31)):
        _paste(image, ARENA_3X3_32, mid, 60 + 280 * k, 150)
    found = MarkerDetector(ARENA_3X3_32).search(image)
    assert sorted(d.marker_id for d in found) == [0, 5, 31]


# sha256 of ARENA_3X3_32's bytesList: the markers printed from it. A change would make them unreadable.
ARENA_3X3_32_SHA256 = "c8ff7f2a3db81dfa7378ecb30d940fc158375659ff5959a9fe737b485a6c3c69"


def test_custom_3x3_dictionary_is_identical_on_every_run() -> None:
    """`extendDictionary` with the fixed seed: the same 32 codes here and in a fresh interpreter."""
    import hashlib
    import subprocess
    import sys

    book = get_dictionary(ARENA_3X3_32)
    assert (book.markerSize, book.bytesList.shape[0]) == (3, 32)
    assert hashlib.sha256(book.bytesList.tobytes()).hexdigest() == ARENA_3X3_32_SHA256
    code = (
        "import hashlib; from arena.model.dictionaries import get_dictionary; "
        "print(hashlib.sha256(get_dictionary('ARENA_3X3_32').bytesList.tobytes()).hexdigest())"
    )
    fresh = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60
    )
    assert fresh.stdout.strip() == ARENA_3X3_32_SHA256


@pytest.mark.parametrize("size", [(1080, 1920), (540, 960)])
def test_empty_frames_give_no_detections(size: tuple[int, int]) -> None:
    """A blank or noise-only frame yields nothing (no false ids)."""
    rng = np.random.default_rng(0)
    image = np.clip(rng.normal(128, 20, size), 0, 255).astype(np.uint8)
    detector = MarkerDetector("DICT_4X4_1000")
    assert detector.search(image) == []
    assert detector.refine(image, []) == []


def test_mosaic_search_maps_markers_back_from_packed_regions() -> None:
    """Regions packed into one mosaic: one detector call, corners back in frame coordinates."""
    image = np.full((600, 900), 255, np.uint8)
    truth = {
        mid: _paste(image, "DICT_4X4_1000", mid, x, y)
        for mid, x, y in ((11, 60, 80), (12, 500, 90), (13, 300, 380))
    }
    detector = MarkerDetector("DICT_4X4_1000")
    regions = regions_around([Detection(m, c) for m, c in truth.items()], image.shape)
    found = detector.search_mosaic(image, regions)
    assert sorted(d.marker_id for d in found) == [11, 12, 13]
    for det in found:
        assert np.abs(det.corners - truth[det.marker_id]).max() < 1.0
    # A region holding only part of a marker yields nothing rather than a wrong quad.
    x0, y0, x1, y1 = regions[0]
    assert detector.search_mosaic(image, [(x0, y0, (x0 + x1) // 2, y1)]) == []


def test_mosaic_search_skips_candidates_under_the_given_side() -> None:
    """`min_side_px` is in frame pixels whatever the mosaic's size: markers above it are found,
    smaller quads are not even candidates."""
    image = np.full((600, 900), 255, np.uint8)
    truth = {
        mid: _paste(image, "DICT_4X4_1000", mid, x, y)
        for mid, x, y in ((11, 60, 80), (12, 500, 90))
    }
    side = Detection(11, truth[11]).side_px
    detector = MarkerDetector("DICT_4X4_1000")
    regions = regions_around([Detection(m, c) for m, c in truth.items()], image.shape)
    assert len(detector.search_mosaic(image, regions, min_side_px=0.5 * side)) == 2
    assert detector.search_mosaic(image, regions, min_side_px=1.5 * side) == []
    assert len(detector.search_mosaic(image, regions)) == 2  # the detector's own minimum again


def test_seed001_dictionary_is_extend_dictionary_with_the_default_seed() -> None:
    """`DICT_3X3_32` is seed 001's set (extendDictionary(32, 3), default seed), not ARENA_3X3_32,
    and its markers are detected by id."""
    seed_book = cv2.aruco.extendDictionary(32, 3)
    book = get_dictionary("DICT_3X3_32")
    np.testing.assert_array_equal(book.bytesList, seed_book.bytesList)
    assert not np.array_equal(book.bytesList, get_dictionary(ARENA_3X3_32).bytesList)
    image = np.full((500, 900), 255, np.uint8)
    for k, mid in enumerate((0, 17, 31)):
        _paste(image, "DICT_3X3_32", mid, 60 + 280 * k, 150)
    found = MarkerDetector("DICT_3X3_32").search(image)
    assert sorted(d.marker_id for d in found) == [0, 17, 31]


@pytest.mark.parametrize(
    ("name", "shape"),
    [("DICT_4X4_32", (4, 32)), ("DICT_5X5_7", (5, 7)), ("DICT_8X8_2", (8, 2))],
)
def test_generated_dictionaries_by_name(name: str, shape: tuple[int, int]) -> None:
    """Any DICT_<D>X<D>_<N> OpenCV does not predefine is extendDictionary(N, D), default seed."""
    book = get_dictionary(name)
    assert (book.markerSize, book.bytesList.shape[0]) == shape
    np.testing.assert_array_equal(
        book.bytesList, cv2.aruco.extendDictionary(shape[1], shape[0]).bytesList
    )


def test_predefined_names_stay_predefined() -> None:
    """DICT_4X4_50 is OpenCV's predefined set, not a generated one of the same shape."""
    predefined = cv2.aruco.getPredefinedDictionary(cv2.aruco.DICT_4X4_50)
    np.testing.assert_array_equal(get_dictionary("DICT_4X4_50").bytesList, predefined.bytesList)
    assert generated_shape("DICT_4X4_50") is None


@pytest.mark.parametrize(
    ("name", "reason"),
    [
        ("DICT_3X4_32", "is not a marker dictionary"),
        ("DICT_3X3_032", "is not a marker dictionary"),
        ("dict_3x3_32", "is not a marker dictionary"),
        ("DICT_2X2_4", "markers of 2x2 bits are outside 3..8"),
        ("DICT_12X12_4", "markers of 12x12 bits are outside 3..8"),
        ("DICT_4X4_5000", "5000 markers is outside 1..1000"),
    ],
)
def test_bad_dictionary_names_say_why(name: str, reason: str) -> None:
    """A name of neither kind, or out of the generated limits, is refused before any work."""
    problem = dictionary_problem(name)
    assert problem is not None and reason in problem
    with pytest.raises(KeyError, match=reason):
        get_dictionary(name)


def test_mosaic_maps_quads_back_by_the_crop_their_centre_is_in() -> None:
    """Each quad is shifted by its own crop's offset; one that leaves its crop (spanning two) or
    lies in the gaps maps to None."""
    from arena.vision.mosaic import Mosaic

    mosaic = Mosaic()
    image = np.zeros((400, 600), np.uint8)
    packed = mosaic.pack(image, [(100, 50, 160, 130), (400, 300, 450, 340)])
    assert packed.shape[0] >= 80 and packed.shape[1] >= 110
    (tall_x, tall_y, *_), (low_x, low_y, *_) = mosaic._placements  # the taller crop first
    square = np.array([[5.0, 5.0], [15.0, 5.0], [15.0, 15.0], [5.0, 15.0]])
    in_tall, in_low = square + np.array([tall_x, tall_y]), square + np.array([low_x, low_y])
    spanning = in_tall + np.array(
        [0.0, 68.0]
    )  # its centre in the 80 px tall crop, two corners below
    gap = np.full((4, 2), 1.0)
    mapped = mosaic.quads_to_source(np.array([in_tall, in_low, spanning, gap]))
    np.testing.assert_array_equal(mapped[0], square + np.array([100, 50]))
    np.testing.assert_array_equal(mapped[1], square + np.array([400, 300]))
    assert mapped[2] is None and mapped[3] is None
