"""Marker dictionaries by name.

Three kinds of name:
- every OpenCV predefined one (`DICT_4X4_1000`, `DICT_APRILTAG_36h11`, …);
- `DICT_<D>X<D>_<N>` that OpenCV does not predefine: `cv2.aruco.extendDictionary(N, D)` with
  OpenCV's default random seed, which is how seed 001's marker generator made its markers
  (`DICT_3X3_32` is seed 001's set);
- `ARENA_3X3_32`: Arena's own earlier 3x3 set (`extendDictionary(32, 3)` with seed 1202, a
  different set of codes from `DICT_3X3_32`), kept unchanged because markers printed with it exist.
"""

from __future__ import annotations

import functools
import re

import cv2

ARENA_3X3_32 = "ARENA_3X3_32"
# The seed of ARENA_3X3_32; changing it changes every printed marker, so it is fixed forever.
_ARENA_3X3_SEED = 1202
_ARENA_3X3_COUNT = 32

_GENERATED = re.compile(r"DICT_([1-9]\d?)X([1-9]\d?)_([1-9]\d{0,4})")
# Limits of a generated dictionary, decided before generating it: extendDictionary's cost grows
# with both (1000 markers of 5x5 take about 9 s, of 8x8 about 40 s); 3x3 is the smallest marker
# ArUco detects reliably, 8x8 bigger than any predefined one.
GENERATED_BITS = (3, 8)
GENERATED_MAX_MARKERS = 1000


def predefined_names() -> tuple[str, ...]:
    """Names of the OpenCV predefined dictionaries (both AprilTag spellings are accepted)."""
    return tuple(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")))


def dictionary_names() -> tuple[str, ...]:
    """The fixed names (predefined and ARENA_3X3_32); `DICT_<D>X<D>_<N>` are valid besides."""
    return (*predefined_names(), ARENA_3X3_32)


def generated_shape(name: str) -> tuple[int, int] | None:
    """(bits D, count N) when `name` has the `DICT_<D>X<D>_<N>` form and OpenCV does not
    predefine it, else None (whether or not D and N are within the limits)."""
    match = _GENERATED.fullmatch(name)
    if match is None or hasattr(cv2.aruco, name):
        return None
    across, down, count = (int(g) for g in match.groups())
    if across != down:
        return None
    return across, count


def dictionary_problem(name: str) -> str | None:
    """Why `name` is not a dictionary this program can use, or None when it is."""
    if name == ARENA_3X3_32 or (name.startswith("DICT_") and hasattr(cv2.aruco, name)):
        return None
    shape = generated_shape(name)
    if shape is None:
        return (
            f"{name!r} is not a marker dictionary: use an OpenCV name (DICT_4X4_1000, "
            f"DICT_APRILTAG_36h11, …), DICT_<D>X<D>_<N> (extendDictionary(N, D) with OpenCV's "
            f"default seed, as seed 001 made DICT_3X3_32) or {ARENA_3X3_32}"
        )
    bits, count = shape
    low, high = GENERATED_BITS
    if not low <= bits <= high:
        return f"{name!r}: markers of {bits}x{bits} bits are outside {low}..{high}"
    if not 1 <= count <= GENERATED_MAX_MARKERS:
        return f"{name!r}: {count} markers is outside 1..{GENERATED_MAX_MARKERS}"
    return None


@functools.cache
def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    """Return the dictionary called `name`; raise KeyError saying why a name is not one."""
    problem = dictionary_problem(name)
    if problem is not None:
        raise KeyError(problem)
    if name == ARENA_3X3_32:
        # extendDictionary with a fixed seed is deterministic: the same 32 markers on every run.
        return cv2.aruco.extendDictionary(_ARENA_3X3_COUNT, 3, randomSeed=_ARENA_3X3_SEED)
    shape = generated_shape(name)
    if shape is not None:
        bits, count = shape
        # No randomSeed argument: OpenCV's default (0), exactly as seed 001's generator called it.
        return cv2.aruco.extendDictionary(count, bits)
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def dictionary_size(name: str) -> int:
    """Number of markers (valid ids are 0..size-1) in the dictionary called `name`."""
    return int(get_dictionary(name).bytesList.shape[0])
