"""3D keypoints from 2D detections in calibrated views: RANSAC view selection with confidence-weighted DLT
(Algorithm 1 of the paper's appendix), vectorised over keypoints and frames.

Per keypoint, hypotheses triangulate a random subset of `sample_views` views, count the views whose detection lies
within `threshold` pixels of the hypothesis' reprojection, re-triangulate on those inliers and keep the best; the
number of hypotheses adapts to the inlier ratio found so far, I = log(1 - p) / log(1 - (inliers / views)^v), as in
Algorithm 1. Every keypoint of every frame runs at once: hypotheses are drawn in rounds of `batch` per keypoint, and
a keypoint leaves the loop when its adaptive budget is spent. Two choices differ from the listing, both
configurable:

- `selection: inliers` ranks hypotheses by inlier count first and mean reprojection error second. The listing's
  rule (`selection: mean_error`, the smallest mean error among hypotheses with more than `min_inliers - 1` inliers)
  prefers the smallest inlier set that passes, since fewer views always fit a point more closely.
- The adaptive ratio divides by the views that detected the keypoint, not by all cameras: a view that did not detect
  it can never be an inlier.

The winner is refined by Gauss-Newton on the reprojection error of its inliers in pixels (the DLT minimises an
algebraic error), its inliers are recomputed once and refined again (one local optimisation step, as LO-RANSAC
does). The refinement weighs inliers equally: confidence picks and weights the views of the DLT, but once a view is
an inlier its confidence says little about its pixel error (equal weights: 4.49 mm vs 4.77 mm on the benchmark rig).
"""

from __future__ import annotations

import logging
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera, project_many
from smplxlite.io.cameras import read_cameras_json, select_cameras
from smplxlite.io.keypoints import read_views, write_annots, write_keypoints3d
from smplxlite.io.tables import write_summary
from smplxlite.settings import schema_settings

if TYPE_CHECKING:
    import pandas

log = logging.getLogger(__name__)


ROUND_HYPOTHESES = 4096  # hypotheses per round below which rounds draw more per keypoint (a speed knob only)


class TriangulationError(SmplxliteError):
    """Inputs of triangulation that do not fit together; the message says which."""


@schema_settings("triangulation")
class TriangulationSettings:
    """threshold: reprojection threshold tau in pixels; confidence: RANSAC confidence p; sample_views: views per
    hypothesis v; max_iterations: cap of the adaptive hypothesis count I per keypoint; batch: hypotheses drawn per
    keypoint and round; min_inliers: fewest inlier views a keypoint needs; min_confidence: detections below it are
    missing; selection: 'inliers' or 'mean_error' (see the module docstring); refine_iterations: Gauss-Newton steps
    on the winner; seed: of the view sampling."""

    threshold: float
    confidence: float
    sample_views: int
    max_iterations: int
    batch: int
    min_inliers: int
    min_confidence: float
    selection: str
    refine_iterations: int
    seed: int

    def __post_init__(self) -> None:
        if self.selection not in ("inliers", "mean_error"):
            raise TriangulationError(
                f"triangulation.selection must be 'inliers' or 'mean_error', got {self.selection!r}"
            )
        if self.sample_views < 2 or self.min_inliers < 2:
            raise TriangulationError("triangulation.sample_views and min_inliers must be at least 2")
        if not 0 < self.confidence < 1:
            raise TriangulationError(f"triangulation.confidence must lie in (0, 1), got {self.confidence}")


@dataclass
class Triangulation:
    """points: (F, J, 4) world x, y, z in metres and confidence (0 = missing, coordinates 0); inliers: (F, J, C) bool,
    the views each point rests on; error: (F, J) mean reprojection error over the inliers in pixels (NaN where
    missing); reprojected: (F, C, J, 3) the points projected into every view (distorted pixels) with the point's
    confidence where it lands in front of the camera and inside its image, else 0; hypotheses: (F, J) how many
    hypotheses each keypoint drew."""

    points: np.ndarray
    inliers: np.ndarray
    error: np.ndarray
    reprojected: np.ndarray
    hypotheses: np.ndarray


def triangulate(
    keypoints2d: np.ndarray,
    cameras: list[Camera],
    settings: TriangulationSettings = TriangulationSettings(),
) -> Triangulation:
    """RANSAC triangulation of keypoints2d: (F, C, J, 3) pixels x, y and confidence per frame, view and keypoint
    (confidence 0 or NaN coordinates = not detected), seen by `cameras` (C, in the same order)."""
    observations = _Observations.of(keypoints2d, cameras, settings.min_confidence)
    frames, views, joints = observations.shape
    rng = np.random.default_rng(settings.seed)
    best = _Best.empty(observations.valid, settings)
    # hypothesis 0 uses every view that detected the keypoint: a keypoint without outliers is done with it
    active = np.flatnonzero(best.views >= 2)
    best.update(active, *_score(observations, active, observations.valid[active, None], settings), drawn=1)
    active = best.unfinished(active)
    while len(active):
        # at least `batch` per keypoint; more once few keypoints are left, so that the last hard ones (low inlier
        # ratios, large budgets) take a few rounds of ROUND_HYPOTHESES rather than many small ones
        remaining = int((best.budget[active] - best.drawn[active]).max())
        size = int(np.clip(ROUND_HYPOTHESES // len(active), settings.batch, max(settings.batch, remaining)))
        hypotheses = _sample_views(observations.valid[active], settings.sample_views, size, rng)
        best.update(active, *_score(observations, active, hypotheses, settings), drawn=size)
        active = best.unfinished(active)
    best_inliers, best_count, drawn, count = best.inliers, best.count, best.drawn, best.views

    found = np.flatnonzero(best_count >= settings.min_inliers)
    points = np.zeros((len(count), 3))
    inliers = np.zeros_like(best_inliers)
    if len(found):
        points[found], inliers[found] = observations.refine(found, best_inliers[found], settings)
    error = np.full(len(count), np.nan)
    if len(found):
        residual = observations.errors(found, points[found][:, None])[:, 0]
        error[found] = np.where(inliers[found], residual, 0).sum(-1) / np.maximum(inliers[found].sum(-1), 1)
    confidence = np.where(inliers, observations.confidence, 0).sum(-1) / np.maximum(inliers.sum(-1), 1)
    confidence[inliers.sum(-1) < settings.min_inliers] = 0.0
    points[confidence == 0] = 0.0
    result3d = np.concatenate([points, confidence[:, None]], axis=1).reshape(frames, joints, 4)
    return Triangulation(
        points=result3d,
        inliers=inliers.reshape(frames, joints, views),
        error=np.where(confidence > 0, error, np.nan).reshape(frames, joints),
        reprojected=reproject(result3d, cameras),
        hypotheses=drawn.reshape(frames, joints),
    )


def triangulate_chunk(
    keypoints2d_dir: str | os.PathLike,
    cameras_path: str | os.PathLike,
    frames: list[int],
    settings: TriangulationSettings,
    out_dir: str | os.PathLike,
) -> "pandas.DataFrame":
    """Triangulate the 2D keypoints of `frames` from keypoints2d_dir/<cam>/<frame:06d>.json (EasyMocap annots, one
    folder per RGB camera) with the calibration `cameras_path` (cameras.json). Writes out_dir/<frame:06d>.json
    (EasyMocap keypoints3d), out_dir/repro/<cam>/<frame:06d>.json (the reprojections, EasyMocap annots) and
    out_dir/summary.tsv: per frame the keypoints found per part, their mean inlier views, mean reprojection error
    (px) and hypotheses. A frame with no keypoint found is reported in the log and the table."""
    names, keypoints2d = read_views([keypoints2d_dir], frames)
    cameras = select_cameras(read_cameras_json(cameras_path), names, f"{cameras_path} for {keypoints2d_dir}")
    started = time.perf_counter()
    result = triangulate(keypoints2d, cameras, settings)
    out_dir = Path(out_dir)
    rows = []
    for index, frame in enumerate(frames):
        stem = f"{frame:06d}"
        write_keypoints3d(out_dir / f"{stem}.json", result.points[index])
        for view, (name, camera) in enumerate(zip(names, cameras)):
            write_annots(
                out_dir / "repro" / name / f"{stem}.json",
                result.reprojected[index, view],
                camera.width,
                camera.height,
                f"rgb/{name}/{stem}.png",
            )
        found = result.points[index, :, 3] > 0
        row = {"frame": frame}
        for part, keys in (("body", BODY), ("left_hand", LEFT_HAND), ("right_hand", RIGHT_HAND), ("face", FACE)):
            row[f"{part}_found"] = int(found[keys].sum())
        row["mean_inlier_views"] = float(result.inliers[index][found].sum(-1).mean()) if found.any() else 0.0
        row["mean_error_px"] = float(np.nanmean(result.error[index])) if found.any() else float("nan")
        row["hypotheses"] = int(result.hypotheses[index].sum())
        if not found.any():
            log.warning(
                "frame %d: no keypoint seen by %d agreeing views; its fit will have no 3D target",
                frame,
                settings.min_inliers,
            )
        rows.append(row)
    table = write_summary(out_dir, "triangulation", rows)
    elapsed = time.perf_counter() - started
    log.info(
        "triangulated %d frames x %d keypoints from %d views in %.2f s (%.1f ms per frame)",
        len(frames),
        keypoints2d.shape[2],
        len(names),
        elapsed,
        1000 * elapsed / max(len(frames), 1),
    )
    return table


def triangulate_dlt(
    keypoints2d: np.ndarray, cameras: list[Camera], views: np.ndarray | None = None, min_confidence: float = 0.05
) -> np.ndarray:
    """Confidence-weighted DLT of every keypoint over all views that detected it (or over the views marked in
    `views`: (F, C, J) bool). keypoints2d: (F, C, J, 3); returns (F, J, 4) x, y, z metres and the mean confidence
    of the views used (0 and zeros where fewer than 2 views remain)."""
    observations = _Observations.of(keypoints2d, cameras, min_confidence)
    frames, count, joints = observations.shape
    use = observations.valid.copy()
    if views is not None:
        use &= np.asarray(views, bool).transpose(0, 2, 1).reshape(-1, count)
    enough = np.flatnonzero(use.sum(-1) >= 2)
    points = np.zeros((len(use), 4))
    if len(enough):
        points[enough, :3] = observations.solve(enough, use[enough, None])[:, 0]
        points[enough, 3] = (observations.confidence[enough] * use[enough]).sum(-1) / use[enough].sum(-1)
    return points.reshape(frames, joints, 4)


def reproject(points: np.ndarray, cameras: list[Camera]) -> np.ndarray:
    """points: (F, J, 4) world points and confidence; returns (F, C, J, 3) distorted pixels with the point's
    confidence where it lies in front of camera c and inside its image (0 and zeros elsewhere)."""
    frames, joints = points.shape[:2]
    flat = points.reshape(-1, 4)
    pixels, depth = project_many(cameras, flat[:, :3])
    size = np.array([[camera.width, camera.height] for camera in cameras])[:, None]
    seen = (depth > 0) & np.all((pixels >= 0) & (pixels < size), axis=-1) & (flat[:, 3] > 0)
    confidence = np.broadcast_to(flat[:, 3], depth.shape)[..., None]
    result = np.where(seen[..., None], np.concatenate([pixels, confidence], axis=-1), 0.0)
    return result.reshape(len(cameras), frames, joints, 3).transpose(1, 0, 2, 3)


@dataclass
class _Best:
    """The best hypothesis so far per keypoint (P,): its inliers (P, C), inlier count, mean error, the adaptive
    hypothesis budget and the hypotheses drawn; views: how many views detected each keypoint."""

    inliers: np.ndarray
    count: np.ndarray
    error: np.ndarray
    budget: np.ndarray
    drawn: np.ndarray
    views: np.ndarray
    settings: TriangulationSettings

    @classmethod
    def empty(cls, valid: np.ndarray, settings: TriangulationSettings) -> "_Best":
        size = len(valid)
        return cls(
            np.zeros_like(valid),
            np.zeros(size, dtype=np.int64),
            np.full(size, np.inf),
            np.full(size, settings.max_iterations, dtype=np.int64),
            np.zeros(size, dtype=np.int64),
            valid.sum(1),
            settings,
        )

    def update(self, points: np.ndarray, inliers: np.ndarray, count: np.ndarray, error: np.ndarray, drawn: int) -> None:
        """Keep, per keypoint of `points` (n,), the best of its hypotheses (n, H, C), (n, H), (n, H) if it beats
        the best so far, and shrink the keypoint's budget to the adaptive count of its inlier ratio."""
        settings = self.settings
        if settings.selection == "inliers":
            pick = np.argmax(count - np.minimum(error, settings.threshold) / (2 * settings.threshold), axis=1)
        else:
            pick = np.argmin(error, axis=1)
        rows = np.arange(len(points))
        inliers, count, error = inliers[rows, pick], count[rows, pick], error[rows, pick]
        if settings.selection == "inliers":
            better = (count > self.count[points]) | ((count == self.count[points]) & (error < self.error[points]))
        else:
            better = error < self.error[points]
        better &= np.isfinite(error)
        chosen = points[better]
        self.inliers[chosen], self.count[chosen], self.error[chosen] = inliers[better], count[better], error[better]
        self.budget[chosen] = _adaptive_iterations(
            self.count[chosen] / self.views[chosen], settings.sample_views, settings.confidence, settings.max_iterations
        )
        self.drawn[points] += drawn

    def unfinished(self, points: np.ndarray) -> np.ndarray:
        return points[self.drawn[points] < self.budget[points]]


def _score(
    observations: "_Observations",
    points: np.ndarray,
    hypotheses: np.ndarray,
    settings: TriangulationSettings,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inliers (n, H, C), inlier counts (n, H) and mean reprojection error over the inliers after re-triangulating
    on them (n, H; infinite below min_inliers) of the view-subset hypotheses (n, H, C) of keypoints `points` (n,).

    With selection 'inliers' only the hypothesis with the most inliers per keypoint is re-triangulated (the
    others cannot win), so H collapses to 1."""
    minimal = observations.solve(points, hypotheses)
    errors = observations.errors(points, minimal)
    inliers = observations.valid[points, None] & (errors < settings.threshold)
    inlier_count = inliers.sum(-1)
    if settings.selection == "inliers":
        spread = np.where(inliers, errors, 0).sum(-1) / np.maximum(inlier_count, 1)
        pick = np.argmax(inlier_count - spread / (2 * settings.threshold), axis=1)
        rows = np.arange(len(points))
        inliers, inlier_count = inliers[rows, pick][:, None], inlier_count[rows, pick][:, None]
    refined = observations.solve(points, inliers)
    errors = observations.errors(points, refined)
    with np.errstate(invalid="ignore"):
        mean_error = np.where(inliers, errors, 0).sum(-1) / np.maximum(inlier_count, 1)
    mean_error = np.where((inlier_count >= settings.min_inliers) & np.isfinite(mean_error), mean_error, np.inf)
    return inliers, inlier_count, mean_error


def _solve_3x3(matrix: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Batched 3 x 3 solve by Cramer's rule (several times faster than np.linalg.solve on many tiny systems):
    matrix (..., 3, 3), rhs (..., 3); NaN where the matrix is singular."""
    a, b, c = matrix[..., 0, :], matrix[..., 1, :], matrix[..., 2, :]
    cofactor = np.stack([np.cross(b, c), np.cross(c, a), np.cross(a, b)], axis=-2)  # rows: adjugate transposed
    determinant = np.einsum("...i,...i->...", a, cofactor[..., 0, :])
    scale = np.abs(matrix).max(axis=(-1, -2)) ** 3
    with np.errstate(all="ignore"):
        solution = np.einsum("...ji,...j->...i", cofactor, rhs) / determinant[..., None]
    solution[np.abs(determinant) <= 1e-12 * scale] = np.nan
    return solution


def _adaptive_iterations(ratio: np.ndarray, sample_views: int, confidence: float, cap: int) -> np.ndarray:
    """Hypotheses needed to draw an all-inlier sample with probability `confidence` at inlier ratio `ratio`."""
    good = np.clip(ratio, 1e-9, 1.0) ** sample_views
    with np.errstate(divide="ignore"):
        needed = np.where(good >= 1.0, 1.0, math.log(1.0 - confidence) / np.log1p(-np.minimum(good, 1.0 - 1e-12)))
    return np.minimum(np.ceil(needed), cap).astype(np.int64)


def _sample_views(valid: np.ndarray, size: int, batch: int, rng: np.random.Generator) -> np.ndarray:
    """valid: (n, C) bool; returns (n, batch, C) bool, `size` distinct valid views per hypothesis (all valid views
    where a keypoint has fewer)."""
    keys = rng.random((len(valid), batch, valid.shape[1]))
    keys[~np.broadcast_to(valid[:, None], keys.shape)] = 2.0
    size = min(size, valid.shape[1])
    chosen = np.argpartition(keys, size - 1, axis=-1)[..., :size]
    mask = np.zeros(keys.shape, dtype=bool)
    np.put_along_axis(mask, chosen, True, axis=-1)
    return mask & valid[:, None]


@dataclass
class _Observations:
    """Detections as normalised (undistorted, K^-1) image points per keypoint and view, flattened over frames
    and keypoints: normalised (P, C, 2), confidence (P, C), valid (P, C) bool; per view the world-to-camera R
    (C, 3, 3), t (C, 3) and the focal length in pixels (C,) that turns normalised errors back into pixels."""

    normalised: np.ndarray
    confidence: np.ndarray
    valid: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray
    focal: np.ndarray
    shape: tuple[int, int, int]

    def __post_init__(self) -> None:
        # world points (.., 3) @ stacked_rotation (3, 3C) gives all views' camera x, then y, then z in one product
        self.stacked_rotation = self.rotation.transpose(2, 1, 0).reshape(3, -1)
        self.stacked_translation = self.translation.T.reshape(-1)
        # per keypoint and view the DLT rows' outer products (P, C, 16): a view subset's normal matrix is then one
        # weighted sum, (P, H, C) @ (P, C, 16)
        # weighted sum, (P, H, C) @ (P, C, 16). With rows x p3 - p1 and y p3 - p2 of the view's [R | t] = (p1; p2; p3),
        # the sum is (x^2 + y^2) p3 p3' - x (p1 p3' + p3 p1') - y (p2 p3' + p3 p2') + p1 p1' + p2 p2': four
        # per-camera constants mixed per keypoint
        p1, p2, p3 = np.concatenate([self.rotation, self.translation[:, :, None]], axis=2).transpose(1, 0, 2)
        outer = lambda a, b: (a[:, :, None] * b[:, None, :]).reshape(-1, 16)  # noqa: E731  (C, 16)
        x, y = self.normalised[..., 0, None], self.normalised[..., 1, None]
        self.normal_terms = (
            (x * x + y * y) * outer(p3, p3)
            - x * (outer(p1, p3) + outer(p3, p1))
            - y * (outer(p2, p3) + outer(p3, p2))
            + outer(p1, p1)
            + outer(p2, p2)
        )
        # the hypothesis loop runs in float32: a third faster, and its answers are refined by Gauss-Newton anyway
        # (the same mean error to 0.01 mm on the test rig)
        for name in (
            "normalised",
            "confidence",
            "focal",
            "rotation",
            "translation",
            "stacked_rotation",
            "stacked_translation",
            "normal_terms",
        ):
            setattr(self, name, getattr(self, name).astype(np.float32))

    @classmethod
    def of(cls, keypoints2d: np.ndarray, cameras: list[Camera], min_confidence: float) -> "_Observations":
        keypoints2d = np.asarray(keypoints2d, dtype=np.float64)
        if keypoints2d.ndim != 4 or keypoints2d.shape[-1] != 3:
            raise TriangulationError(f"keypoints2d must be (frames, views, keypoints, 3), got {keypoints2d.shape}")
        frames, views, joints, _ = keypoints2d.shape
        if views != len(cameras):
            raise TriangulationError(f"keypoints2d has {views} views but {len(cameras)} cameras were given")
        finite = np.isfinite(keypoints2d).all(-1)
        confidence = np.where(finite, keypoints2d[..., 2], 0.0)
        valid = confidence >= max(min_confidence, 1e-12)
        normalised = np.zeros((frames, views, joints, 2))
        for index, camera in enumerate(cameras):
            pixels = np.where(valid[:, index, :, None], keypoints2d[:, index, :, :2], camera.K[:2, 2])
            normalised[:, index] = camera.undistort(pixels.reshape(-1, 2)).reshape(frames, joints, 2)
        to_points = lambda array: np.moveaxis(array, 1, 2).reshape(frames * joints, views, *array.shape[3:])  # noqa: E731
        return cls(
            normalised=to_points(normalised),
            confidence=to_points(confidence[..., None])[..., 0],
            valid=to_points(valid[..., None])[..., 0],
            rotation=np.stack([camera.R for camera in cameras]),
            translation=np.stack([camera.t for camera in cameras]),
            focal=np.array([0.5 * (camera.K[0, 0] + camera.K[1, 1]) for camera in cameras]),
            shape=(frames, views, joints),
        )

    def solve(self, points: np.ndarray, views: np.ndarray) -> np.ndarray:
        """Confidence-weighted DLT of keypoints `points` (n,) over the view masks `views` (n, H, C) bool; returns
        (n, H, 3) world points (NaN where fewer than 2 views)."""
        weight = views * (self.confidence[points, None] ** 2)
        normal = (weight @ self.normal_terms[points]).reshape(*views.shape[:2], 4, 4)
        solution = _solve_3x3(normal[..., :3, :3], -normal[..., :3, 3])
        solution[views.sum(-1) < 2] = np.nan
        return solution

    def errors(self, points: np.ndarray, world: np.ndarray) -> np.ndarray:
        """Reprojection errors in pixels of world points (n, H, 3) of keypoints `points` (n,) in every view:
        (n, H, C); infinite behind a camera or for NaN points."""
        views = len(self.rotation)
        camera = world @ self.stacked_rotation + self.stacked_translation  # (n, H, 3C): all x, then all y, then all z
        with np.errstate(all="ignore"):
            inverse_depth = 1.0 / camera[..., 2 * views :]
            du = camera[..., :views] * inverse_depth - self.normalised[points, None, :, 0]
            dv = camera[..., views : 2 * views] * inverse_depth - self.normalised[points, None, :, 1]
            error = np.sqrt(du * du + dv * dv) * self.focal
        return np.where((inverse_depth > 0) & np.isfinite(error), error, np.inf)

    def refine(
        self, points: np.ndarray, inliers: np.ndarray, settings: TriangulationSettings
    ) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Newton on the weighted reprojection error of each keypoint's inliers, then one update of the
        inlier set and a second refinement. points: (n,); inliers: (n, C) bool; returns (n, 3) and (n, C)."""
        world = self.solve(points, inliers[:, None])[:, 0]
        world = self._gauss_newton(points, inliers, world, settings.refine_iterations)
        updated = self.valid[points] & (self.errors(points, world[:, None])[:, 0] < settings.threshold)
        keep = updated.sum(-1) >= settings.min_inliers
        changed = keep & np.any(updated != inliers, axis=-1)
        if np.any(changed):
            again = self.solve(points[changed], updated[changed, None])[:, 0]
            world[changed] = self._gauss_newton(points[changed], updated[changed], again, settings.refine_iterations)
            inliers = inliers.copy()
            inliers[changed] = updated[changed]
        return world, inliers

    def _gauss_newton(self, points: np.ndarray, inliers: np.ndarray, world: np.ndarray, iterations: int) -> np.ndarray:
        weight = (inliers * self.focal) ** 2  # pixel-scaled squared residual weights (n, C)
        views = len(self.rotation)
        for _ in range(iterations):
            camera = world @ self.stacked_rotation + self.stacked_translation
            x, y = camera[:, :views], camera[:, views : 2 * views]
            inverse_depth = 1.0 / np.maximum(camera[:, 2 * views :], 1e-6)
            u, v = x * inverse_depth, y * inverse_depth
            residual = np.stack([u - self.normalised[points, :, 0], v - self.normalised[points, :, 1]], axis=-1)
            # d(u, v) / d(camera point) = [[1, 0, -u], [0, 1, -v]] / z, then through R to the world point
            projection = np.zeros((*u.shape, 2, 3))
            projection[..., 0, 0] = projection[..., 1, 1] = inverse_depth
            projection[..., 0, 2], projection[..., 1, 2] = -u * inverse_depth, -v * inverse_depth
            jacobian = (projection @ self.rotation).reshape(len(world), 2 * views, 3)
            weighted = jacobian * np.repeat(weight, 2, axis=1)[..., None]
            normal = weighted.transpose(0, 2, 1) @ jacobian
            gradient = (weighted * residual.reshape(len(world), 2 * views, 1)).sum(1)
            step = _solve_3x3(normal, -gradient)
            world = np.where(np.isfinite(step).all(-1, keepdims=True), world + step, world)
        return world
