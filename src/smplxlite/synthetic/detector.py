"""A simulated 2D keypoint detector: projects ground-truth keypoints into a view and corrupts them the way OpenPose
does: pixel noise, drop-outs of occluded keypoints, left/right swaps of whole limbs and gross outliers, with
confidences. Writes EasyMocap's annots layout (smplxlite.io.keypoints) so that existing tools read the files."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smplxlite.body.keypoints import mirror_index
from smplxlite.geometry import Camera
from smplxlite.io.keypoints import read_annots
from smplxlite.io.keypoints import write_annots as write_annots_file
from smplxlite.render import RayScene
from smplxlite.settings import schema_settings

__all__ = ["Detections", "DetectorNoise", "detect", "keypoint_visibility", "read_annots", "write_annots"]


@schema_settings("synthetic/detector")
class DetectorNoise:
    """pixel_noise: standard deviation (pixels) of the error of a good detection; dropout: fraction of visible
    keypoints missed; occluded_detected: fraction of occluded keypoints still reported (at low confidence); swap:
    fraction of views in which left and right are exchanged; outlier: fraction of keypoints replaced by a point
    anywhere in the person's box."""

    pixel_noise: float
    dropout: float
    occluded_detected: float
    swap: float
    outlier: float


@dataclass
class Detections:
    """keypoints: (118, 3) pixels (x, y) and confidence (0 where not detected), in smplxlite.body.keypoints order;
    and what was done to them, for tests: visible, outlier (118,) bool and swapped (bool)."""

    keypoints: np.ndarray
    visible: np.ndarray
    outlier: np.ndarray
    swapped: bool


def keypoint_visibility(scene: RayScene, camera: Camera, points: np.ndarray, tolerance: np.ndarray) -> np.ndarray:
    """(M,) bool: keypoints (M, 3) whose ray from the camera reaches them, or stops at most `tolerance` (M,) metres
    short (joints sit inside limbs, so their tolerance covers the limb's half thickness)."""
    directions = points - camera.centre
    distance = np.linalg.norm(directions, axis=1)
    directions /= distance[:, None]
    hits = scene.cast(np.broadcast_to(camera.centre, points.shape).copy(), directions)
    return hits.distance >= distance - tolerance


def detect(
    points: np.ndarray, visible: np.ndarray, camera: Camera, noise: DetectorNoise, rng: np.random.Generator
) -> Detections:
    """Simulated detections in `camera` of keypoints (118, 3) world, with their visibility (118,)."""
    pixels = camera.project(points)
    count = len(points)
    in_image = (
        (pixels[:, 0] >= 0) & (pixels[:, 0] < camera.width) & (pixels[:, 1] >= 0) & (pixels[:, 1] < camera.height)
    )
    in_front = camera.world_to_camera(points)[:, 2] > 0
    seen = visible & in_image & in_front
    detected = seen & (rng.random(count) >= noise.dropout)
    occluded_report = ~seen & in_image & in_front & (rng.random(count) < noise.occluded_detected)
    observed = pixels + rng.normal(0, noise.pixel_noise, pixels.shape)
    confidence = np.where(detected, rng.beta(8, 2, count), 0.0)
    confidence = np.where(occluded_report, rng.beta(2, 6, count), confidence)
    outlier = (detected | occluded_report) & (rng.random(count) < noise.outlier)
    box = (
        _box(pixels[in_image & in_front])
        if np.any(in_image & in_front)
        else np.array([0, 0, camera.width, camera.height])
    )
    observed[outlier] = rng.uniform(box[:2], box[2:], (outlier.sum(), 2))
    confidence[outlier] = rng.beta(4, 3, outlier.sum())
    swapped = bool(rng.random() < noise.swap)
    keypoints = np.c_[observed, confidence]
    keypoints[confidence == 0, :2] = 0.0
    if swapped:
        keypoints = keypoints[mirror_index()]
    return Detections(keypoints, seen, outlier, swapped)


def write_annots(path, detections: Detections, camera: Camera, image_name: str) -> None:
    """Write `detections` of a view of `camera` as EasyMocap annots (smplxlite.io.keypoints.write_annots)."""
    write_annots_file(path, detections.keypoints, camera.width, camera.height, image_name)


def _box(pixels: np.ndarray, margin: float = 0.1) -> np.ndarray:
    low, high = pixels.min(0), pixels.max(0)
    pad = margin * (high - low)
    return np.concatenate([low - pad, high + pad])
