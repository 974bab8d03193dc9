"""RANSAC triangulation (Algorithm 1) on cameras and points whose answer is known, and against pycolmap's LO-RANSAC."""

from __future__ import annotations

import numpy as np
import pytest

from smplxlite.testing import RING_HEIGHT, RING_WIDTH
from smplxlite.testing import camera_ring as ring
from smplxlite.testing import observe_points as observe
from smplxlite.triangulation import TriangulationError, TriangulationSettings, reproject, triangulate, triangulate_dlt


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(2)
    truth = rng.uniform([-0.4, 0.1, -0.3], [0.4, 1.8, 0.3], (6, 118, 3))
    return ring(12), truth


def errors_mm(points, truth):
    return np.linalg.norm(points[..., :3] - truth, axis=-1) * 1000


def test_exact_detections_give_exact_points(scene):
    cameras, truth = scene
    detections, _ = observe(cameras, truth, noise=0.0)
    result = triangulate(detections, cameras)
    seen = detections[..., 2] > 0
    # undistortion is iterative (OpenCV's 5 steps); 0.05 mm is far below any pixel's footprint (about 6 mm here)
    assert errors_mm(result.points, truth).max() < 0.05
    assert np.all(result.hypotheses == 1)  # every view an inlier: the all-view hypothesis ends the search
    assert np.array_equal(result.inliers, seen.transpose(0, 2, 1))
    np.testing.assert_allclose(result.reprojected[..., :2][seen], detections[..., :2][seen], atol=1e-3)


def test_ransac_ignores_outliers_and_matches_dlt_on_the_true_inliers(scene):
    cameras, truth = scene
    detections, good = observe(cameras, truth, noise=1.0, outliers=0.15, dropout=0.2)
    ours = errors_mm(triangulate(detections, cameras).points, truth).mean()
    all_views = errors_mm(triangulate_dlt(detections, cameras), truth).mean()
    oracle = errors_mm(triangulate_dlt(detections, cameras, views=good), truth).mean()
    # goals of the triangulation issue: at most half the all-view DLT error, within 1.2x of DLT on the true inliers
    assert ours <= 0.5 * all_views
    assert ours <= 1.2 * oracle
    assert ours < 8.0  # 1 px is about 6 mm at 2.5 m with this lens; 10 of 12 views average it down


def test_paper_selection_rule_also_rejects_outliers(scene):
    cameras, truth = scene
    detections, good = observe(cameras, truth, noise=1.0, outliers=0.15)
    settings = TriangulationSettings(selection="mean_error", min_inliers=4)
    oracle = errors_mm(triangulate_dlt(detections, cameras, views=good), truth).mean()
    assert errors_mm(triangulate(detections, cameras, settings).points, truth).mean() <= 1.2 * oracle


def test_a_left_right_swapped_view_is_left_out(scene):
    cameras, truth = scene
    detections, _ = observe(cameras, truth[:1], noise=0.5)
    left, right = 5, 2  # left and right elbow in body25
    swapped = detections.copy()
    swapped[0, 3, [left, right]] = detections[0, 3, [right, left]]
    result = triangulate(swapped, cameras)
    assert not result.inliers[0, left, 3] and not result.inliers[0, right, 3]
    assert errors_mm(result.points[:, [left, right]], truth[:1, [left, right]]).max() < 5.0


def test_keypoints_seen_by_fewer_than_two_views_are_missing(scene):
    cameras, truth = scene
    detections, _ = observe(cameras, truth[:1])
    detections[0, 1:, 7] = 0.0  # keypoint 7 only in view 0
    detections[0, :, 8] = 0.0  # keypoint 8 nowhere
    detections[0, 2:, 9, 2] = 0.01  # keypoint 9: below min_confidence in all but two views
    detections[0, :, 10, 0] = np.nan  # keypoint 10: NaN coordinates count as not detected
    result = triangulate(detections, cameras, TriangulationSettings(min_inliers=2))
    for missing in (7, 8, 10):
        assert result.points[0, missing, 3] == 0.0 and np.all(result.points[0, missing, :3] == 0.0)
        assert np.isnan(result.error[0, missing])
        assert np.all(result.reprojected[0, :, missing] == 0.0)
    assert result.points[0, 9, 3] > 0 and result.inliers[0, 9].sum() == 2
    assert np.all(np.isfinite(result.points))
    # two views always nearly agree (one epipolar constraint): by default a point needs a third to confirm it
    assert triangulate(detections, cameras).points[0, 9, 3] == 0.0


def test_adaptive_budget_grows_with_the_outlier_ratio(scene):
    cameras, truth = scene
    settings = TriangulationSettings(max_iterations=1000)
    clean = triangulate(observe(cameras, truth, noise=1.0)[0], cameras, settings)
    noisy = triangulate(observe(cameras, truth, noise=1.0, outliers=0.4)[0], cameras, settings)
    assert np.median(clean.hypotheses) == 1
    # inlier ratio 0.6 and v = 2: log(0.001) / log(1 - 0.36) = 15.5 hypotheses, drawn in rounds of `batch`
    assert 9 <= np.median(noisy.hypotheses) <= 64
    assert noisy.hypotheses.max() <= settings.max_iterations + settings.batch


def test_reprojection_marks_points_outside_the_image(scene):
    cameras, _ = scene
    points = np.array([[[0.0, 1.0, 0.0, 0.9], [0.0, 1.0, 50.0, 0.9], [0.0, 1.0, 0.0, 0.0]]])
    result = reproject(points, cameras)
    assert np.all(result[0, :, 0, 2] == 0.9)
    assert np.all(result[0, :, 2] == 0.0)  # a missing point projects nowhere
    assert np.sum(result[0, :, 1, 2] > 0) < len(cameras)  # 50 m away along z: behind or outside most cameras


def test_bad_inputs_are_named():
    cameras = ring(3)
    with pytest.raises(TriangulationError, match="3 cameras"):
        triangulate(np.zeros((1, 4, 118, 3)), cameras)
    with pytest.raises(TriangulationError, match="frames, views, keypoints, 3"):
        triangulate(np.zeros((4, 118, 3)), cameras)
    with pytest.raises(TriangulationError, match="selection"):
        TriangulationSettings(selection="best")


def test_at_least_as_accurate_as_pycolmap_lo_ransac(scene):
    pycolmap = pytest.importorskip("pycolmap")
    cameras, truth = scene
    detections, _ = observe(cameras, truth, noise=1.0, outliers=0.15, dropout=0.2)
    result = triangulate(detections, cameras)
    ours = errors_mm(result.points, truth).reshape(-1)
    options = pycolmap.EstimateTriangulationOptions()
    options.residual_type = pycolmap.TriangulationResidualType.REPROJECTION_ERROR
    options.ransac.max_error = TriangulationSettings().threshold
    options.ransac.random_seed = 0
    colmap_cameras = [
        pycolmap.Camera(
            model="OPENCV",
            width=RING_WIDTH,
            height=RING_HEIGHT,
            params=[c.K[0, 0], c.K[1, 1], c.K[0, 2], c.K[1, 2], *c.dist[:4]],
        )
        for c in cameras
    ]
    poses = [pycolmap.Rigid3d(pycolmap.Rotation3d(c.R), c.t) for c in cameras]
    theirs = []
    for frame in range(truth.shape[0]):
        for joint in range(truth.shape[1]):
            seen = np.flatnonzero(detections[frame, :, joint, 2] > 0)
            estimate = pycolmap.estimate_triangulation(
                detections[frame, seen, joint, :2], [poses[i] for i in seen], [colmap_cameras[i] for i in seen], options
            )
            theirs.append(np.nan if estimate is None else np.linalg.norm(estimate["xyz"] - truth[frame, joint]) * 1000)
    theirs = np.array(theirs)
    both = (result.points[..., 3].reshape(-1) > 0) & np.isfinite(theirs)
    # equal or lower error where both give a point; 3 % covers the sampling noise of two estimators on 708 points
    assert ours[both].mean() <= 1.03 * theirs[both].mean()
    # ours leaves out points that only two views see (min_inliers 3); pycolmap triangulates those
    assert both.sum() >= 0.98 * np.isfinite(theirs).sum()
