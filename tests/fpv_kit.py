"""Finding painted landmarks in first-person frames and screenshots (shared by the FPV tests)."""

from __future__ import annotations

import cv2
import numpy as np


def colour_mask(image: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    """Pixels close in hue to a saturated BGR colour (robust to noise and JPEG chroma blur)."""
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV).astype(int)
    want = cv2.cvtColor(np.uint8([[colour]]), cv2.COLOR_BGR2HSV)[0, 0].astype(int)
    hue = np.abs(hsv[..., 0] - want[0])
    hue = np.minimum(hue, 180 - hue)
    return (hue < 12) & (hsv[..., 1] > 110) & (hsv[..., 2] > 80)


def centroid(mask: np.ndarray) -> np.ndarray:
    """The centroid (x, y) of a binary mask, which must hold a visible blob."""
    m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
    assert m["m00"] > 20, "the landmark is not in the image"
    return np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
