"""A simulated 2D keypoint detector: projects ground-truth keypoints into a view and corrupts them the way OpenPose
does: pixel noise, drop-outs of occluded keypoints, left/right swaps of whole limbs and gross outliers, with
confidences. Writes EasyMocap's annots layout so that existing tools read the files."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, NUM_KEYPOINTS, RIGHT_HAND, mirror_index
from smplxlite.io.atomic import write_text_atomic
from smplxlite.io.cameras import Camera
from smplxlite.render import RayScene

# OpenPose's 70 face points: 17 contour points first, then the 51 we keep, then the 2 pupils
_FACE70_KEPT = slice(17, 68)


@dataclass(frozen=True)
class DetectorNoise:
    """pixel_noise: standard deviation (pixels) of the error of a good detection; dropout: fraction of visible
    keypoints missed; occluded_detected: fraction of occluded keypoints still reported (at low confidence); swap:
    fraction of views in which left and right are exchanged; outlier: fraction of keypoints replaced by a point
    anywhere in the person's box."""

    pixel_noise: float = 1.5
    dropout: float = 0.03
    occluded_detected: float = 0.1
    swap: float = 0.02
    outlier: float = 0.02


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


def detect(points: np.ndarray, visible: np.ndarray, camera: Camera, noise: DetectorNoise, rng: np.random.Generator) -> Detections:
    """Simulated detections in `camera` of keypoints (118, 3) world, with their visibility (118,)."""
    pixels = camera.project(points)
    count = len(points)
    in_image = (pixels[:, 0] >= 0) & (pixels[:, 0] < camera.width) & (pixels[:, 1] >= 0) & (pixels[:, 1] < camera.height)
    in_front = camera.world_to_camera(points)[:, 2] > 0
    seen = visible & in_image & in_front
    detected = seen & (rng.random(count) >= noise.dropout)
    occluded_report = ~seen & in_image & in_front & (rng.random(count) < noise.occluded_detected)
    observed = pixels + rng.normal(0, noise.pixel_noise, pixels.shape)
    confidence = np.where(detected, rng.beta(8, 2, count), 0.0)
    confidence = np.where(occluded_report, rng.beta(2, 6, count), confidence)
    outlier = (detected | occluded_report) & (rng.random(count) < noise.outlier)
    box = _box(pixels[in_image & in_front]) if np.any(in_image & in_front) else np.array([0, 0, camera.width, camera.height])
    observed[outlier] = rng.uniform(box[:2], box[2:], (outlier.sum(), 2))
    confidence[outlier] = rng.beta(4, 3, outlier.sum())
    swapped = bool(rng.random() < noise.swap)
    keypoints = np.c_[observed, confidence]
    keypoints[confidence == 0, :2] = 0.0
    if swapped:
        keypoints = keypoints[mirror_index()]
    return Detections(keypoints, seen, outlier, swapped)


def annots_json(detections: Detections, camera: Camera, image_name: str) -> dict:
    """EasyMocap's annots of one view (one person, id 0): body25 'keypoints', 'handl2d', 'handr2d' (21 each) and
    'face2d' (OpenPose's 70, the contour and pupils at zero confidence)."""
    keypoints = detections.keypoints
    face70 = np.zeros((70, 3))
    face70[_FACE70_KEPT] = keypoints[FACE]
    found = keypoints[keypoints[:, 2] > 0, :2]
    box = _box(found) if len(found) else np.zeros(4)
    return {
        "filename": image_name, "height": camera.height, "width": camera.width,
        "annots": [{
            "personID": 0, "bbox": [*np.round(box, 2).tolist(), 1.0 if len(found) else 0.0],
            "keypoints": _rows(keypoints[BODY]), "handl2d": _rows(keypoints[LEFT_HAND]),
            "handr2d": _rows(keypoints[RIGHT_HAND]), "face2d": _rows(face70), "isKeyframe": False,
        }],
    }


def read_annots(path) -> np.ndarray:
    """(118, 3) keypoints of person 0 of an EasyMocap annots file, in smplxlite.body.keypoints order."""
    data = json.loads(open(path).read())
    person = data["annots"][0]
    keypoints = np.zeros((NUM_KEYPOINTS, 3))
    keypoints[BODY] = person["keypoints"]
    keypoints[LEFT_HAND] = person["handl2d"]
    keypoints[RIGHT_HAND] = person["handr2d"]
    keypoints[FACE] = np.asarray(person["face2d"])[_FACE70_KEPT]
    return keypoints


def write_annots(path, detections: Detections, camera: Camera, image_name: str) -> None:
    write_text_atomic(path, json.dumps(annots_json(detections, camera, image_name)) + "\n")


def _box(pixels: np.ndarray, margin: float = 0.1) -> np.ndarray:
    low, high = pixels.min(0), pixels.max(0)
    pad = margin * (high - low)
    return np.concatenate([low - pad, high + pad])


def _rows(array: np.ndarray) -> list:
    return np.round(array, 3).tolist()
