"""Foreground masks of RGB and IR views from the capture's background plates (stage 2, docs/architecture.md).

RGB: colour difference to the plate after a light blur, except where the change looks like a shadow (darker by a
bounded factor with the same chromaticity). IR: the subject carries its own dot pattern, nearer the projectors than
the walls and floor: the local mean change to the plate, where some pixels brightened (projector shadows, full or
from one projector of several, only darken, so they stay background). Both are cleaned by morphology, keeping the
large components and filling holes. A learned matting model
(ONNX: inputs image and background (1, 3, H, W) in [0, 1], output alpha (1, 1, H, W)) can replace the difference.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import cv2
import numpy as np
from scipy import ndimage

from smplxlite.settings import schema_settings

if TYPE_CHECKING:
    import pandas

log = logging.getLogger(__name__)


@schema_settings("segmentation")
class SegmentationSettings:
    """rgb_threshold: colour distance (0 to 1, per-channel RMS) above which a pixel differs from the plate;
    shadow_ratio: (low, high) brightness ratio to the plate that may be a shadow; shadow_chroma: chromaticity change a
    shadow may bring; ir_threshold: local mean IR change (0 to 1) of the subject; ir_brightening: local mean of the
    IR brightening over the plate that the subject's own dots bring, above what sensor noise alone gives (about 0.008
    for the default sensor); ir_window: pixels of the IR local means; blur: Gaussian sigma (pixels) before
    differencing; opening, closing: structuring element sizes (pixels);
    min_component: components smaller than this fraction of the largest are dropped; max_hole: holes up to this
    fraction of the foreground's area are filled, larger ones (the gap between an arm on the hip and the body) stay
    background; model: ONNX matting model used for RGB views instead of the difference (None: none)."""

    rgb_threshold: float
    shadow_ratio: tuple[float, float]
    shadow_chroma: float
    ir_threshold: float
    ir_brightening: float
    ir_window: int
    blur: float
    opening: int
    closing: int
    min_component: float
    max_hole: float
    model: str | None


def rgb_mask(image: np.ndarray, background: np.ndarray, settings: SegmentationSettings) -> np.ndarray:
    """(H, W) bool foreground of an RGB view (H, W, 3) in [0, 1] against its plate (H, W, 3)."""
    if settings.model:
        return clean_mask(onnx_alpha(settings.model, image, background) > 0.5, settings)
    image, background = (_blur(x, settings.blur) for x in (image, background))
    distance = np.sqrt(np.mean((image - background) ** 2, axis=2))
    brightness = image.sum(2) / np.maximum(background.sum(2), 1e-4)
    chroma = np.abs(
        image / np.maximum(image.sum(2, keepdims=True), 1e-4)
        - background / np.maximum(background.sum(2, keepdims=True), 1e-4)
    ).sum(2)
    shadow = (
        (brightness > settings.shadow_ratio[0])
        & (brightness < settings.shadow_ratio[1])
        & (chroma < settings.shadow_chroma)
    )
    return clean_mask((distance > settings.rgb_threshold) & ~shadow, settings)


def ir_mask(image: np.ndarray, background: np.ndarray, settings: SegmentationSettings) -> np.ndarray:
    """(H, W) bool foreground of an IR view (H, W) or (H, W, 1) in [0, 1] against its plate: where the dot pattern
    changed (the local mean of |image - plate| exceeds ir_threshold) without darkening to a projector shadow (local
    brightness under shadow_ratio[0] of the plate's) and with some pixels brighter than the plate (the local mean of
    max(image - plate, 0) above ir_brightening: a partial shadow, one projector of several blocked, only darkens)."""
    image, background = (np.asarray(x, dtype=np.float32).reshape(x.shape[0], x.shape[1]) for x in (image, background))
    size = (settings.ir_window, settings.ir_window)
    difference = image - background
    change = cv2.blur(np.abs(difference), size)
    shadow = cv2.blur(image, size) < settings.shadow_ratio[0] * cv2.blur(background, size)
    # a shadow cast by one projector of several only takes light away; the subject's own dots also add some
    brightened = cv2.blur(np.clip(difference, 0, None), size) > settings.ir_brightening
    changed = ((change > settings.ir_threshold) & ~shadow & brightened).astype(np.uint8)
    # the local mean spreads a change by half its window: erode it back
    spread = settings.ir_window // 2
    changed = cv2.erode(changed, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (spread + 1,) * 2))
    return clean_mask(changed.astype(bool), settings)


def clean_mask(mask: np.ndarray, settings: SegmentationSettings) -> np.ndarray:
    """Opening, closing, dropping components below min_component of the largest, filling holes up to max_hole."""
    mask = mask.astype(np.uint8)
    if settings.opening > 1:
        mask = cv2.morphologyEx(
            mask, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (settings.opening,) * 2)
        )
    if settings.closing > 1:
        mask = cv2.morphologyEx(
            mask, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (settings.closing,) * 2)
        )
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if count <= 1:
        return np.zeros(mask.shape, dtype=bool)
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.isin(labels, np.flatnonzero(areas >= settings.min_component * areas.max()) + 1)
    holes = ndimage.binary_fill_holes(keep) & ~keep
    count, labels, stats, _ = cv2.connectedComponentsWithStats(holes.astype(np.uint8), connectivity=4)
    small = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] <= settings.max_hole * keep.sum()) + 1
    return keep | np.isin(labels, small)


def onnx_alpha(model_path: str, image: np.ndarray, background: np.ndarray) -> np.ndarray:
    """Alpha (H, W) of a matting model in ONNX format run by onnxruntime on the CPU."""
    from smplxlite.onnx_models import onnx_session

    session = onnx_session(model_path, 2)  # (image, background)
    names = [entry.name for entry in session.get_inputs()]
    as_input = lambda x: np.ascontiguousarray(np.asarray(x, dtype=np.float32).transpose(2, 0, 1)[None])  # noqa: E731
    alpha = session.run(None, {names[0]: as_input(image), names[1]: as_input(background)})[0]
    return np.asarray(alpha).reshape(image.shape[0], image.shape[1])


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1.0 when both are empty)."""
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def _blur(image: np.ndarray, sigma: float) -> np.ndarray:
    image = np.asarray(image, dtype=np.float32)
    return cv2.GaussianBlur(image, (0, 0), sigma) if sigma > 0 else image


def segment_chunk(capture_root, frames: list[int], settings: SegmentationSettings, out_dir) -> "pandas.DataFrame":
    """Masks of every view of `frames` into out_dir/<role>/<cam>/<frame>.png, with out_dir/summary.tsv (role,
    camera, frame, foreground fraction, empty). A frame in which no RGB view sees anybody is reported in the log and
    the table, not failed."""
    from pathlib import Path

    import pandas as pd

    from smplxlite.io.capture import read_capture, validate_capture
    from smplxlite.io.images import read_image, write_image
    from smplxlite.io.tables import write_summary

    capture = read_capture(capture_root)
    validate_capture(capture, frames=frames)
    out_dir = Path(out_dir)
    rows = []
    for role, segment in (("rgb", rgb_mask), ("ir", ir_mask)):
        for camera in capture.rig.cameras_with_role(role):
            background = read_image(capture.background_path(role, camera))
            for frame in frames:
                mask = segment(read_image(capture.view_path(role, camera, frame)), background, settings)
                write_image(out_dir / role / camera / f"{frame:06d}.png", mask.astype(np.float32))
                rows.append(
                    {
                        "role": role,
                        "camera": camera,
                        "frame": frame,
                        "foreground": float(mask.mean()),
                        "empty": not mask.any(),
                    }
                )
    table = pd.DataFrame(rows)
    for frame, group in table[table.role == "rgb"].groupby("frame"):
        if group["empty"].all():
            log.warning("frame %d: nobody in view of any RGB camera; its later stages skip it", frame)
    return write_summary(out_dir, "segmentation", table)
