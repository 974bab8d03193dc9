"""Metrics (docs/architecture.md), one implementation each. Distances in millimetres."""

from __future__ import annotations

import numpy as np

from smplxlite.io.meshes import Mesh


def sample_surface(mesh: Mesh, count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) points drawn uniformly by area on a triangle mesh."""
    corners = mesh.vertices[mesh.faces]
    areas = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    faces = rng.choice(len(areas), size=count, p=areas / areas.sum())
    u, v = rng.random(count), rng.random(count)
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    c = corners[faces]
    return c[:, 0] + u[:, None] * (c[:, 1] - c[:, 0]) + v[:, None] * (c[:, 2] - c[:, 0])


def point_to_surface(points: np.ndarray, mesh: Mesh) -> np.ndarray:
    """(P,) distances in metres from points (P, 3) to the nearest point of the mesh's surface."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32))
    )
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().astype(np.float64)


def rigid_alignment(source: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (3, 3) and translation t (3,) minimising sum |R source + t - target|^2 over points (n, 3) (Kabsch,
    reflections excluded): how evaluations align an estimated world, e.g. calibrated camera centres, to the truth."""
    source, target = np.asarray(source, dtype=np.float64), np.asarray(target, dtype=np.float64)
    source_mean, target_mean = source.mean(0), target.mean(0)
    u, _, vt = np.linalg.svd((target - target_mean).T @ (source - source_mean))
    rotation = u @ np.diag([1.0, 1.0, np.sign(np.linalg.det(u @ vt))]) @ vt
    return rotation, target_mean - rotation @ source_mean


def chamfer(
    prediction: Mesh, truth: Mesh, samples: int = 100_000, seed: int = 0, truth_points: np.ndarray | None = None
) -> dict:
    """Chamfer distance between two meshes: the mean of both directed mean point-to-surface distances over points
    sampled by area (mm), with precision, recall and F-score at 2 mm and 5 mm. truth_points: the ground-truth samples
    to use instead of sampling `truth` (e.g. only its part that cameras see)."""
    rng = np.random.default_rng(seed)
    predicted = sample_surface(prediction, samples, rng)
    reference = sample_surface(truth, samples, rng) if truth_points is None else truth_points
    to_truth = point_to_surface(predicted, truth) * 1000
    to_prediction = point_to_surface(reference, prediction) * 1000
    result = {
        "chamfer_mm": float(0.5 * (to_truth.mean() + to_prediction.mean())),
        "accuracy_mm": float(to_truth.mean()),
        "completeness_mm": float(to_prediction.mean()),
    }
    for threshold in (2, 5):
        precision, recall = float(np.mean(to_truth < threshold)), float(np.mean(to_prediction < threshold))
        result[f"fscore_{threshold}mm"] = 2 * precision * recall / max(precision + recall, 1e-12)
        result[f"precision_{threshold}mm"], result[f"recall_{threshold}mm"] = precision, recall
    return result


def masked_psnr(rendered: np.ndarray, captured: np.ndarray, region: np.ndarray) -> float:
    """PSNR (dB, peak 1) of a render against a captured image (both (H, W, C) in [0, 1]) over the pixels of `region`
    (H, W) bool. The evaluation takes the union of the rendered and the captured foreground masks as the region and
    composites the render over the captured background plate, so that missing or extra geometry costs what it shows
    and an error of the captured mask costs nothing where the render is right. inf when the images agree there, nan
    for an empty region."""
    region = np.asarray(region, bool)
    if not region.any():
        return float("nan")
    difference = np.asarray(rendered, np.float64)[region] - np.asarray(captured, np.float64)[region]
    mse = float(np.mean(difference**2))
    return float("inf") if mse == 0 else float(10 * np.log10(1.0 / mse))


def masked_ssim(
    rendered: np.ndarray, captured: np.ndarray, rendered_mask: np.ndarray, captured_mask: np.ndarray
) -> float:
    """SSIM (pytorch-msssim, Gaussian window 11, sigma 1.5, data range 1) of a render against a captured image (both
    (H, W, C) in [0, 1]) on the bounding box of the union of their foreground masks (H, W) bool, with the background
    zeroed in both; the window shrinks (odd, at least 3) for boxes smaller than 11 pixels. nan when both masks are
    empty."""
    import torch
    from pytorch_msssim import ssim

    union = np.asarray(rendered_mask, bool) | np.asarray(captured_mask, bool)
    if not union.any():
        return float("nan")
    rows, columns = np.flatnonzero(union.any(1)), np.flatnonzero(union.any(0))
    box = np.s_[rows[0] : rows[-1] + 1, columns[0] : columns[-1] + 1]
    a = np.where(rendered_mask[..., None], rendered, 0.0)[box]
    b = np.where(captured_mask[..., None], captured, 0.0)[box]
    window = min(11, *(side - (1 - side % 2) for side in a.shape[:2]))
    if window < 3:
        return float("nan")
    as_batch = lambda image: torch.as_tensor(np.ascontiguousarray(image), dtype=torch.float64).permute(2, 0, 1)[None]  # noqa: E731
    return float(ssim(as_batch(a), as_batch(b), data_range=1.0, win_size=window, size_average=True))
