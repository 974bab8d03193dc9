"""OpenCV's lens model, the one every stage projects and undistorts with: distortion of normalised image
coordinates (k1, k2, p1, p2, k3, k4, k5, k6; the rational model) and its inverse.

Undistortion iterates OpenCV's fixed point to 1e-12 in normalised coordinates or 50 iterations, whichever comes
first: a round trip through `distort` returns the pixel to 1e-6 px over the whole image of a 90-degree lens with
k1 = 0.08 (tested), where OpenCV's default of 5 iterations leaves 5e-5 px there, and more on stronger lenses.
"""

from __future__ import annotations

import cv2
import numpy as np

UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-12)
MAX_COEFFICIENTS = 8


def distort(x, y, coefficients):
    """OpenCV's lens model on normalised image coordinates x, y (numpy arrays or torch tensors, any shape):
    coefficients (k1, k2, p1, p2, k3, k4, k5, k6), each broadcastable against x. Returns the distorted (x, y).
    Arithmetic only, so the same code serves numpy and torch (autograd included)."""
    k1, k2, p1, p2, k3, k4, k5, k6 = coefficients
    r2 = x * x + y * y
    radial = (1 + r2 * (k1 + r2 * (k2 + r2 * k3))) / (1 + r2 * (k4 + r2 * (k5 + r2 * k6)))
    return (x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y)


def coefficient_table(distortions) -> np.ndarray:
    """(8, C) coefficients k1, k2, p1, p2, k3, k4, k5, k6 of C lenses, from a sequence of C OpenCV distortion
    vectors of up to 8 leading coefficients each (zeros where not given)."""
    distortions = [np.asarray(dist, dtype=np.float64).reshape(-1) for dist in distortions]
    table = np.zeros((MAX_COEFFICIENTS, len(distortions)))
    for index, dist in enumerate(distortions):
        if len(dist) > MAX_COEFFICIENTS:
            raise ValueError(
                f"lens {index}: {len(dist)} distortion coefficients; up to {MAX_COEFFICIENTS} "
                "(k1 k2 p1 p2 k3 k4 k5 k6) are supported"
            )
        table[: len(dist), index] = dist
    return table


def undistort_pixels(K: np.ndarray, dist: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    """pixels: (P, 2) distorted pixel coordinates of a camera with intrinsics K (3, 3) and OpenCV distortion dist;
    returns (P, 2) normalised image coordinates (x/z, y/z), to the accuracy stated in the module docstring."""
    pixels = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if not np.any(dist):
        return (pixels - K[:2, 2]) @ np.linalg.inv(K[:2, :2]).T
    return cv2.undistortPoints(
        pixels.reshape(-1, 1, 2), K, np.asarray(dist, dtype=np.float64), R=None, P=None, criteria=UNDISTORT_CRITERIA
    ).reshape(-1, 2)
