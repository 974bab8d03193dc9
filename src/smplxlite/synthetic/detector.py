"""A simulated 2D keypoint detector: projects keypoints into a view and corrupts them the way OpenPose does: pixel
noise, drop-outs, guesses of occluded keypoints, left/right swaps of whole views and of single limbs, and gross
outliers, with confidences whose distributions for seen and hidden keypoints overlap. It aims at its own keypoint
definition (`detector_keypoints`): the body model's keypoints moved by a fixed per-keypoint bias in the frame of the
joint that carries each one, as a real detector's hips and shoulders sit off any body model's joints. Writes
EasyMocap's annots layout (smplxlite.io.keypoints) so that existing tools read the files."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from smplxlite.body.keypoints import BODY, KEYPOINT_NAMES, LEFT_HAND, RIGHT_HAND, mirror_index
from smplxlite.geometry import Camera
from smplxlite.io.keypoints import read_annots
from smplxlite.io.keypoints import write_annots as write_annots_file
from smplxlite.render import RayScene
from smplxlite.settings import schema_settings

__all__ = [
    "LIMBS",
    "Detections",
    "DetectorNoise",
    "detect",
    "detector_bias",
    "detector_keypoints",
    "keypoint_carriers",
    "keypoint_visibility",
    "read_annots",
    "write_annots",
]

# Limbs that a detector can exchange left for right on their own in a view: (name, left keypoints, right keypoints);
# an arm takes its hand with it, since the hand detector crops around the wrist it is given.
_ARM = ("shoulder", "elbow", "wrist")
_LEG = ("hip", "knee", "ankle", "big_toe", "small_toe", "heel")


def _limb(side: str, joints: tuple[str, ...], hand: slice | None) -> np.ndarray:
    names = list(KEYPOINT_NAMES)
    body = [names.index(f"{side}_{joint}") for joint in joints]
    return np.array(body + (list(range(hand.start, hand.stop)) if hand else []))


LIMBS = (
    ("arms", _limb("left", _ARM, LEFT_HAND), _limb("right", _ARM, RIGHT_HAND)),
    ("legs", _limb("left", _LEG, None), _limb("right", _LEG, None)),
)


@schema_settings("synthetic/detector")
class DetectorNoise:
    """pixel_noise: standard deviation (pixels) of the error of a good detection; dropout: fraction of visible
    keypoints missed; occluded_detected: fraction of occluded keypoints still reported; occluded_error: standard
    deviation of a reported occluded keypoint's guess, per axis, as a fraction of the person's box height;
    confidence_visible, confidence_occluded: Beta (a, b) of the confidence of seen and of guessed keypoints; swap:
    fraction of views in which left and right are exchanged; limb_swap: fraction of views in which one limb (the
    arms or the legs, see LIMBS) is; outlier: fraction of keypoints replaced by a point anywhere in the person's box;
    bias, bias_detail: RMS length (metres) of the fixed offset of each body keypoint, and of each hand and face
    keypoint, from the body model's (detector_bias)."""

    pixel_noise: float
    dropout: float
    occluded_detected: float
    occluded_error: float
    confidence_visible: tuple[float, float]
    confidence_occluded: tuple[float, float]
    swap: float
    limb_swap: float
    outlier: float
    bias: float
    bias_detail: float


@dataclass
class Detections:
    """keypoints: (118, 3) pixels (x, y) and confidence (0 where not detected), in smplxlite.body.keypoints order;
    and what was done to them, for tests: visible, outlier (118,) bool, swapped (bool) and limb_swapped (the name
    of the limb of LIMBS exchanged, None if none)."""

    keypoints: np.ndarray
    visible: np.ndarray
    outlier: np.ndarray
    swapped: bool
    limb_swapped: str | None = None


def keypoint_carriers(keypoint_regressor: np.ndarray, skinning_weights: np.ndarray) -> np.ndarray:
    """(M,) the joint that carries each keypoint: the one with the most weight in its regressor row, counting a
    vertex's weight through its skinning weights. keypoint_regressor: (M, N + K); skinning_weights: (N, K)."""
    count = len(skinning_weights)
    through_vertices = np.abs(keypoint_regressor[:, :count]) @ skinning_weights
    return np.argmax(through_vertices + np.abs(keypoint_regressor[:, count:]), axis=1)


def detector_bias(noise: DetectorNoise, rng: np.random.Generator) -> np.ndarray:
    """(118, 3) metres: each keypoint's fixed offset from the body model's keypoint in the frame of its carrier
    joint, isotropic with RMS length `bias` for the body's 25 keypoints and `bias_detail` for hands and face. The
    same for every subject and action of a seed: it is the detector's definition, not a person's."""
    scale = np.full(len(KEYPOINT_NAMES), noise.bias_detail)
    scale[BODY] = noise.bias
    return rng.normal(0.0, 1.0, (len(KEYPOINT_NAMES), 3)) * (scale / np.sqrt(3))[:, None]


def detector_keypoints(keypoints: np.ndarray, transforms: np.ndarray, carriers: np.ndarray, bias: np.ndarray):
    """(M, 3) world: the keypoints the detector aims at, `keypoints` (M, 3) of the body model plus `bias` (M, 3)
    turned by the posed rotation of each one's carrier joint; transforms: (K, 4, 4) the joints' rest-to-posed
    transforms (LBSOutput.transforms)."""
    return keypoints + np.einsum("mij,mj->mi", transforms[carriers, :3, :3], bias)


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
    confidence = np.where(detected, rng.beta(*noise.confidence_visible, count), 0.0)
    confidence = np.where(occluded_report, rng.beta(*noise.confidence_occluded, count), confidence)
    outlier = (detected | occluded_report) & (rng.random(count) < noise.outlier)
    box = (
        _box(pixels[in_image & in_front])
        if np.any(in_image & in_front)
        else np.array([0, 0, camera.width, camera.height])
    )
    observed[outlier] = rng.uniform(box[:2], box[2:], (outlier.sum(), 2))
    confidence[outlier] = rng.beta(4, 3, outlier.sum())
    swapped = bool(rng.random() < noise.swap)
    # draws that the easy detector's settings switch off come last, so that its captures stay as they were
    guessed = occluded_report & ~outlier
    if noise.occluded_error > 0 and guessed.any():
        observed[guessed] += rng.normal(0, noise.occluded_error * (box[3] - box[1]), (guessed.sum(), 2))
    keypoints = np.c_[observed, confidence]
    keypoints[confidence == 0, :2] = 0.0
    limb_swapped = None
    if noise.limb_swap > 0 and rng.random() < noise.limb_swap:
        limb_swapped, left, right = LIMBS[rng.integers(len(LIMBS))]
        keypoints[np.r_[left, right]] = keypoints[np.r_[right, left]]
    if swapped:
        keypoints = keypoints[mirror_index()]
    return Detections(keypoints, seen, outlier, swapped, limb_swapped)


def write_annots(path, detections: Detections, camera: Camera, image_name: str) -> None:
    """Write `detections` of a view of `camera` as EasyMocap annots (smplxlite.io.keypoints.write_annots)."""
    write_annots_file(path, detections.keypoints, camera.width, camera.height, image_name)


def _box(pixels: np.ndarray, margin: float = 0.1) -> np.ndarray:
    low, high = pixels.min(0), pixels.max(0)
    pad = margin * (high - low)
    return np.concatenate([low - pad, high + pad])
