"""IR stereo depth (stage 3, docs/architecture.md): rectify each pair, match with SGBM over the disparities of the
configured
depth range (left and right disparities, sub-pixel, left-right check; optionally the WLS filter from opencv-contrib),
or with a learned matcher given as ONNX; depth and confidence in the rectified left camera, masked to the foreground.

A learned matcher takes two rectified grey images (1, 1, H, W) in [0, 1] (left, right) and returns the left
disparity (1, 1, H, W) in pixels, as CREStereo-style exports do.
"""

from __future__ import annotations

import logging

import cv2
import numpy as np

from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Rectification, rectify_pair
from smplxlite.settings import schema_settings

log = logging.getLogger(__name__)
MAX_DISPARITIES = 512  # SGBM's cost grows with the search range; wider ranges mean a depth_range far beyond the volume


class StereoError(SmplxliteError):
    """A stereo pair cannot be rectified or matched; the message names the pair."""


@schema_settings("stereo")
class StereoSettings:
    """depth_range: metres searched and kept (near, far), the capture volume's depths from the IR cameras;
    num_disparities: SGBM search range in pixels (a multiple of 16) from the far depth's disparity, None to cover the
    whole depth_range; block_size: SGBM window (odd); pre_filter_cap: clip of SGBM's x-derivative pre-filter (1 to
    63; a wider clip keeps the dot pattern's contrast, which sharpens the sub-pixel fit); uniqueness, speckle_window,
    speckle_range: SGBM filters;
    filter: 'lr' (SGBM's sub-pixel disparity, confidence from the left-right agreement) or 'wls' (the WLS filter of
    opencv-contrib, smoothed and filled; on dot patterns it is no more accurate and drops the silhouette's rim);
    wls_lambda, wls_sigma: WLS smoothing; min_confidence: confidence (0 to 1) below which depth is dropped;
    max_lr_difference: pixels by which left and right disparities may disagree; model: ONNX matcher replacing SGBM
    (None: SGBM)."""

    num_disparities: int | None
    block_size: int
    pre_filter_cap: int
    uniqueness: int
    speckle_window: int
    speckle_range: int
    filter: str
    wls_lambda: float
    wls_sigma: float
    min_confidence: float
    max_lr_difference: float
    depth_range: tuple[float, float]
    model: str | None

    def __post_init__(self):
        if self.filter not in ("lr", "wls"):
            raise StereoError(f"stereo.filter must be 'lr' or 'wls', got '{self.filter}'")


def pair_depth(
    left: np.ndarray,
    right: np.ndarray,
    left_mask: np.ndarray | None,
    rectification: Rectification,
    settings: StereoSettings,
) -> tuple[np.ndarray, np.ndarray]:
    """Depth (H, W) float32, metres along the rectified left camera's axis (0 where invalid), and confidence (H, W)
    in [0, 1], from IR images (H, W) in [0, 1] of the pair; left_mask: (H, W) bool foreground of the left view in its
    original (unrectified) image, or None to keep everything."""
    (lx, ly), (rx, ry) = rectification.maps

    def as_bytes(image: np.ndarray) -> np.ndarray:
        grey = np.asarray(image, dtype=np.float32).reshape(image.shape[0], image.shape[1])
        return np.round(np.clip(grey, 0, 1) * 255).astype(np.uint8)

    left_r = cv2.remap(as_bytes(left), lx, ly, cv2.INTER_LINEAR)
    right_r = cv2.remap(as_bytes(right), rx, ry, cv2.INTER_LINEAR)
    focal = rectification.camera.K[0, 0]
    if settings.model:
        disparity, confidence = _onnx_disparity(settings.model, left_r, right_r), None
    else:
        disparity, confidence = _sgbm(
            left_r, right_r, disparity_search(focal * rectification.baseline, settings), settings
        )
    valid = disparity > 0.5
    depth = np.where(valid, focal * rectification.baseline / np.maximum(disparity, 1e-6), 0.0)
    valid &= (depth >= settings.depth_range[0]) & (depth <= settings.depth_range[1])
    if confidence is None:
        confidence = valid.astype(np.float32)
    valid &= confidence >= settings.min_confidence
    if left_mask is not None:
        mask_r = cv2.remap(left_mask.astype(np.uint8), lx, ly, cv2.INTER_NEAREST) > 0
        valid &= mask_r
    return np.where(valid, depth, 0.0).astype(np.float32), np.where(valid, confidence, 0.0).astype(np.float32)


def disparity_search(focal_baseline: float, settings: StereoSettings) -> tuple[int, int]:
    """(min_disparity, num_disparities) in pixels that SGBM searches for a rectified pair whose focal length times
    baseline is `focal_baseline` (pixel metres): from the far depth's disparity over num_disparities, or up to the
    near depth's when that is None."""
    near, far = settings.depth_range
    if not 0 < near < far:
        raise StereoError(f"stereo.depth_range must be 0 < near < far, got {list(settings.depth_range)}")
    low = int(np.floor(focal_baseline / far))
    if settings.num_disparities is not None:
        return low, settings.num_disparities
    count = int(np.ceil((focal_baseline / near - low) / 16) * 16)
    if count > MAX_DISPARITIES:
        raise StereoError(
            f"stereo.depth_range {list(settings.depth_range)} spans {count} pixels of disparity for this "
            f"rig (focal x baseline {focal_baseline:.1f} px m), more than {MAX_DISPARITIES}: raise near"
        )
    return low, count


def _sgbm(
    left: np.ndarray, right: np.ndarray, search: tuple[int, int], settings: StereoSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Left disparity (pixels, float) and its confidence in [0, 1]; search: (min_disparity, num_disparities).
    filter 'lr': SGBM's own sub-pixel disparity, confidence falling linearly with the left-right disagreement to 0 at
    max_lr_difference; 'wls': the WLS filter's disparity and confidence."""
    block = settings.block_size
    matcher = cv2.StereoSGBM_create(
        minDisparity=search[0],
        numDisparities=search[1],
        blockSize=block,
        P1=8 * block * block,
        P2=32 * block * block,
        preFilterCap=settings.pre_filter_cap,
        uniquenessRatio=settings.uniqueness,
        speckleWindowSize=settings.speckle_window,
        speckleRange=settings.speckle_range,
        disp12MaxDiff=int(np.ceil(settings.max_lr_difference)),
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    right_matcher = cv2.ximgproc.createRightMatcher(matcher)
    left_disparity = matcher.compute(left, right)
    right_disparity = right_matcher.compute(right, left)
    raw = left_disparity.astype(np.float32) / 16.0
    found = raw >= search[0]  # SGBM marks occlusions and failed checks below the search range
    if settings.filter == "lr":
        # the right view's disparity (negative, OpenCV's convention) at the pixel each left disparity points to
        columns = np.arange(raw.shape[1])[None, :] - np.round(raw).astype(int)
        found &= columns >= 0
        rows = np.broadcast_to(np.arange(raw.shape[0])[:, None], raw.shape)
        back = np.zeros_like(raw)
        back[found] = -right_disparity[rows[found], columns[found]].astype(np.float32) / 16.0
        confidence = np.clip(1.0 - np.abs(raw - back) / max(settings.max_lr_difference, 1e-6), 0.0, 1.0)
        confidence[~found] = 0.0
        return raw, confidence.astype(np.float32)
    wls = cv2.ximgproc.createDisparityWLSFilter(matcher)
    wls.setLambda(settings.wls_lambda)
    wls.setSigmaColor(settings.wls_sigma)
    filtered = wls.filter(left_disparity, left, disparity_map_right=right_disparity).astype(np.float32) / 16.0
    confidence = wls.getConfidenceMap().astype(np.float32) / 255.0
    # where SGBM itself found nothing (occlusions, left-right failures), the filter's fill-in is not trusted
    confidence[~found] = 0.0
    return filtered, confidence


def _onnx_disparity(model_path: str, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    from smplxlite.onnx_models import onnx_session

    session = onnx_session(model_path, 2)  # (left, right)
    names = [entry.name for entry in session.get_inputs()]
    as_input = lambda image: (image.astype(np.float32) / 255.0)[None, None]  # noqa: E731
    disparity = session.run(None, {names[0]: as_input(left), names[1]: as_input(right)})[0]
    return np.asarray(disparity, dtype=np.float32).reshape(left.shape)


def depth_chunk(capture_root, masks_dir, cameras_json, frames: list[int], settings: StereoSettings, out_dir) -> None:
    """Depth of every stereo pair of the capture at `frames`, written as the depth folder of `smplxlite.io.depth`:
    out_dir/<left>/<frame:06d>_depth.exr (channels `Z`, metres in the rectified left camera, and `confidence`) and
    out_dir/rectified.json with the rectified left cameras by pair (cameras.json format, named after the left
    camera)."""
    from pathlib import Path

    from smplxlite.io.cameras import read_cameras_json, select_cameras
    from smplxlite.io.capture import read_capture
    from smplxlite.io.depth import write_depth, write_rectified_cameras
    from smplxlite.io.images import read_image
    from smplxlite.logs import Progress

    capture = read_capture(capture_root)
    cameras = read_cameras_json(cameras_json)
    pairs = capture.rig.stereo_pairs
    select_cameras(cameras, [name for pair in pairs for name in pair], f"{cameras_json} for {capture_root}")
    out_dir = Path(out_dir)
    rectified = {}
    progress = Progress("stereo pairs x frames", len(pairs) * len(frames), log)
    for left, right in pairs:
        rectification = rectify_pair(cameras[left], cameras[right], f"{left}-{right}")
        rectified[left] = rectification.camera
        for frame in frames:
            mask = read_image(Path(masks_dir) / "ir" / left / f"{frame:06d}.png")[..., 0] > 0.5
            depth, confidence = pair_depth(
                read_image(capture.view_path("ir", left, frame)),
                read_image(capture.view_path("ir", right, frame)),
                mask,
                rectification,
                settings,
            )
            write_depth(out_dir, left, frame, depth, confidence)
            progress.step()
    write_rectified_cameras(out_dir, rectified)
