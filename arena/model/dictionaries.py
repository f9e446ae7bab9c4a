"""Marker dictionaries by name: every OpenCV predefined one plus the custom ARENA_3X3_32."""

from __future__ import annotations

import functools

import cv2

ARENA_3X3_32 = "ARENA_3X3_32"
# The seed of ARENA_3X3_32; changing it changes every printed marker, so it is fixed forever.
_ARENA_3X3_SEED = 1202
_ARENA_3X3_COUNT = 32


def predefined_names() -> tuple[str, ...]:
    """Names of the OpenCV predefined dictionaries (both AprilTag spellings are accepted)."""
    return tuple(sorted(n for n in dir(cv2.aruco) if n.startswith("DICT_")))


def dictionary_names() -> tuple[str, ...]:
    """Every dictionary name a config or command may use."""
    return (*predefined_names(), ARENA_3X3_32)


@functools.cache
def get_dictionary(name: str) -> cv2.aruco.Dictionary:
    """Return the dictionary called `name`; raise KeyError naming the known ones otherwise."""
    if name == ARENA_3X3_32:
        # extendDictionary with a fixed seed is deterministic: the same 32 markers on every run.
        return cv2.aruco.extendDictionary(_ARENA_3X3_COUNT, 3, randomSeed=_ARENA_3X3_SEED)
    if not name.startswith("DICT_") or not hasattr(cv2.aruco, name):
        raise KeyError(
            f"unknown marker dictionary {name!r}; use a cv2.aruco DICT_* name or {ARENA_3X3_32}"
        )
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


def dictionary_size(name: str) -> int:
    """Number of markers (valid ids are 0..size-1) in the dictionary called `name`."""
    return int(get_dictionary(name).bytesList.shape[0])
