"""Triangulation accuracy and speed: ours (Algorithm 1, batched) vs pycolmap's LO-RANSAC estimate_triangulation (a
per-point loop), an EasyMocap-style exhaustive search over view pairs (per point), all-view DLT and DLT on the true
inlier views, on the same inputs. Prints TSV rows.

Scenarios: `ring16` (118 keypoints x 16 views at 400 x 300, 1 px noise, 15 % gross outliers, 20 % drop-outs: the
reference case of the triangulation issue) and `demo` (the demo capture's simulated detections with the true
cameras, its 8 frames repeated to 80 for timing; needs `make demo` first). The per-point loops (pycolmap, the
exhaustive search) run on the first 10 frames, their time scaled to all.

    python benchmarks/triangulation.py [--frames 50] [--demo resources/captures/demo]
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path

import numpy as np

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, RIGHT_HAND
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.keypoints import read_keypoints3d
from smplxlite.testing import camera_ring as ring  # the tests' known-answer rig
from smplxlite.testing import observe_points as observe
from smplxlite.triangulation import TriangulationSettings, read_views, triangulate, triangulate_dlt


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=50, help="frames of the ring16 scenario")
    parser.add_argument("--demo", default="resources/captures/demo", help="root of the demo captures")
    arguments = parser.parse_args()
    print(
        "scenario\tmethod\tframes\tviews\tms_per_frame\tframes_per_s\tspeed_vs_pycolmap\tmean_mm\tbody_mm\thands_mm\tface_mm\tmissing"
    )
    rng = np.random.default_rng(2)
    cameras = ring(16)
    truth = rng.uniform([-0.4, 0.1, -0.3], [0.4, 1.8, 0.3], (arguments.frames, 118, 3))
    detections, good = observe(cameras, truth, noise=1.0, outliers=0.15, dropout=0.2)
    compare("ring16", detections, good, truth, cameras, TriangulationSettings())
    demo = Path(arguments.demo)
    captures = sorted(path.parent for path in demo.glob("*/*/annots"))
    if not captures:
        print(f"# no demo captures under {demo}: run `make demo` first", file=sys.stderr)
        return
    stacks = []
    for capture in captures:
        # the triangulation is judged against what the detector aims at (its own keypoint definition, biased from
        # the body model's); captures of the first releases have only the body model's, which their detector aimed at
        aimed = capture / "gt" / "detector_keypoints3d"
        truth_folder = aimed if aimed.is_dir() else capture / "gt" / "keypoints3d"
        frames = sorted(int(path.stem) for path in truth_folder.glob("*.json"))
        names, views = read_views([capture / "annots"], frames)
        gt_cameras = read_cameras_json(capture / "gt" / "cameras.json")
        stacks.append((views, np.stack([read_keypoints3d(truth_folder / f"{f:06d}.json")[:, :3] for f in frames])))
    # the demo's 8 frames, repeated to 80 so that per-frame times are not dominated by fixed costs
    views = np.tile(np.concatenate([v for v, _ in stacks]), (10, 1, 1, 1))
    truth = np.tile(np.concatenate([t for _, t in stacks]), (10, 1, 1))
    demo_cameras = [gt_cameras[name] for name in names]
    compare("demo", views, _true_inliers(views, truth, demo_cameras, 4.5), truth, demo_cameras, TriangulationSettings())


def compare(scenario, detections, good, truth, cameras, settings) -> None:
    frames, views = detections.shape[:2]
    results = {}
    triangulate(detections[:1], cameras, settings)  # warm-up (imports, caches)
    started = time.perf_counter()
    ours = triangulate(detections, cameras, settings).points
    results["ours"] = (ours, time.perf_counter() - started, frames)
    # the per-point loops run on the first `slow` frames; their time is scaled to all frames
    slow = min(frames, SLOW_FRAMES)
    scale = frames / slow
    started = time.perf_counter()
    colmap = _pycolmap(detections[:slow], cameras, settings)
    results["pycolmap"] = (_padded(colmap, frames), scale * (time.perf_counter() - started), slow)
    started = time.perf_counter()
    exhaustive = _exhaustive(detections[:slow], cameras, settings)
    results["exhaustive_pairs"] = (_padded(exhaustive, frames), scale * (time.perf_counter() - started), slow)
    started = time.perf_counter()
    results["dlt_all_views"] = (triangulate_dlt(detections, cameras), time.perf_counter() - started, frames)
    started = time.perf_counter()
    results["dlt_true_inliers"] = (
        triangulate_dlt(detections, cameras, views=good),
        time.perf_counter() - started,
        frames,
    )
    reference = results["pycolmap"][1]
    for method, (points, seconds, used) in results.items():
        points, truth_used = points[:used], truth[:used]
        found = points[..., 3] > 0
        error = np.linalg.norm(points[..., :3] - truth_used, axis=-1) * 1000
        part = lambda keys: error[:, keys][found[:, keys]].mean()  # noqa: E731
        print(
            f"{scenario}\t{method}\t{used}\t{views}\t{1000 * seconds / frames:.3f}\t{frames / seconds:.1f}\t"
            f"{reference / seconds:.2f}\t{error[found].mean():.2f}\t{part(BODY):.2f}\t"
            f"{part(np.r_[LEFT_HAND, RIGHT_HAND]):.2f}\t{part(FACE):.2f}\t{int((~found).sum())}"
        )


SLOW_FRAMES = 10


def _padded(points: np.ndarray, frames: int) -> np.ndarray:
    return np.concatenate([points, np.zeros((frames - len(points), *points.shape[1:]))])


def _pycolmap(detections, cameras, settings) -> np.ndarray:
    import pycolmap

    options = pycolmap.EstimateTriangulationOptions()
    options.residual_type = pycolmap.TriangulationResidualType.REPROJECTION_ERROR
    options.ransac.max_error = settings.threshold
    options.ransac.random_seed = 0
    colmap_cameras = [
        pycolmap.Camera(
            model="OPENCV",
            width=c.width,
            height=c.height,
            params=[c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2], *np.r_[c.dist, np.zeros(4)][:4]],
        )
        for c in cameras
    ]
    poses = [pycolmap.Rigid3d(pycolmap.Rotation3d(c.R), c.t) for c in cameras]
    frames, _, joints, _ = detections.shape
    points = np.zeros((frames, joints, 4))
    for frame in range(frames):
        for joint in range(joints):
            seen = np.flatnonzero(detections[frame, :, joint, 2] >= settings.min_confidence)
            if len(seen) < 2:
                continue
            estimate = pycolmap.estimate_triangulation(
                detections[frame, seen, joint, :2], [poses[i] for i in seen], [colmap_cameras[i] for i in seen], options
            )
            if estimate is not None:
                points[frame, joint] = [*estimate["xyz"], 1.0]
    return points


def _exhaustive(detections, cameras, settings) -> np.ndarray:
    """Every pair of views per keypoint, one keypoint at a time (as EasyMocap's scripts loop over view
    combinations, on undistorted keypoints with pinhole projections): the pair with the most inliers,
    re-triangulated on them."""
    import cv2

    frames, views, joints, _ = detections.shape
    detections = detections.copy()
    for index, camera in enumerate(cameras):
        pixels = detections[:, index, :, :2].reshape(-1, 1, 2)
        detections[:, index, :, :2] = cv2.undistortPoints(pixels, camera.K, camera.dist, P=camera.K).reshape(
            frames, joints, 2
        )
    points = np.zeros((frames, joints, 4))
    projections = np.stack([camera.projection for camera in cameras])
    for frame in range(frames):
        for joint in range(joints):
            seen = np.flatnonzero(detections[frame, :, joint, 2] >= settings.min_confidence)
            if len(seen) < 2:
                continue
            observed = detections[frame, seen, joint]
            best, best_count = None, 0
            for a, b in itertools.combinations(range(len(seen)), 2):
                point = _dlt([projections[seen[a]], projections[seen[b]]], observed[[a, b]])
                errors = _errors(projections[seen], point, observed)
                inliers = errors < settings.threshold
                if inliers.sum() > best_count:
                    best, best_count = inliers, inliers.sum()
            if best_count >= settings.min_inliers:
                points[frame, joint, :3] = _dlt(projections[seen[best]], observed[best])
                points[frame, joint, 3] = observed[best, 2].mean()
    return points


def _dlt(projections, observed) -> np.ndarray:
    rows = []
    for projection, (x, y, confidence) in zip(projections, observed):
        rows += [confidence * (x * projection[2] - projection[0]), confidence * (y * projection[2] - projection[1])]
    _, _, vt = np.linalg.svd(np.array(rows))
    return vt[-1, :3] / vt[-1, 3]


def _errors(projections, point, observed) -> np.ndarray:
    projected = projections @ np.r_[point, 1.0]
    return np.linalg.norm(projected[:, :2] / projected[:, 2:] - observed[:, :2], axis=1)


def _true_inliers(detections, truth, cameras, radius) -> np.ndarray:
    """(F, C, J) views whose detection lies within `radius` pixels of the true keypoint's projection."""
    good = np.zeros(detections.shape[:3], dtype=bool)
    for index, camera in enumerate(cameras):
        pixels = camera.project(truth.reshape(-1, 3)).reshape(*truth.shape[:2], 2)
        good[:, index] = (np.linalg.norm(detections[:, index, :, :2] - pixels, axis=-1) < radius) & (
            detections[:, index, :, 2] > 0
        )
    return good


if __name__ == "__main__":
    main()
