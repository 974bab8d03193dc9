"""The one camera model: OpenCV's lens model and its inverse, projection, rectification helpers."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from smplxlite.geometry import Camera, depth_to_points, intrinsics, look_at, pixel_grid, project_many, undistort_pixels


def wide_lens(width=800, height=600):
    """A wide camera (90 degrees) with the strongest distortion the synthetic rigs draw (k1 up to 0.06) and more."""
    return look_at(
        [0.3, 1.5, 2.5],
        [0.0, 1.0, 0.0],
        intrinsics(width, height, 90.0),
        width,
        height,
        dist=np.array([0.08, -0.03, 4e-4, -3e-4, 0.005]),
    )


def test_projection_is_opencvs():
    camera = wide_lens()
    points = np.random.default_rng(0).uniform([-0.8, 0.2, -0.5], [0.8, 1.8, 0.5], (500, 3))
    rvec, _ = cv2.Rodrigues(camera.R)
    expected, _ = cv2.projectPoints(points.reshape(-1, 1, 3), rvec, camera.t, camera.K, camera.dist)
    np.testing.assert_allclose(camera.project(points), expected.reshape(-1, 2), atol=1e-9)
    many, depth = project_many([camera, camera], points)
    np.testing.assert_allclose(many[1], expected.reshape(-1, 2), atol=1e-9)
    np.testing.assert_allclose(depth[0], camera.world_to_camera(points)[:, 2])


def test_undistortion_inverts_the_lens_to_the_stated_accuracy_over_the_whole_image():
    """The module's claim: a round trip pixel -> normalised -> pixel returns within 1e-6 px, corners included,
    where OpenCV's default 5 iterations leave a visible error there."""
    camera = wide_lens()
    pixels = pixel_grid(camera.width, camera.height)[::7]
    normalised = camera.undistort(pixels)
    rays = np.c_[normalised, np.ones(len(normalised))]
    back = Camera(K=camera.K, dist=camera.dist, width=camera.width, height=camera.height).project(rays)
    assert np.abs(back - pixels).max() < 1e-6
    default = cv2.undistortPoints(pixels.reshape(-1, 1, 2), camera.K, camera.dist).reshape(-1, 2)
    coarse = Camera(K=camera.K, dist=camera.dist).project(np.c_[default, np.ones(len(default))])
    assert np.abs(coarse - pixels).max() > 1e-5  # OpenCV's default: tens of times the stated bound (measured 5e-5 px)


def test_undistortion_without_distortion_is_the_inverse_pinhole():
    K = intrinsics(640, 480, 60.0)
    pixels = np.array([[0.0, 0.0], [319.5, 239.5], [639.0, 479.0]])
    expected = (pixels - K[:2, 2]) / K[0, 0]
    np.testing.assert_allclose(undistort_pixels(K, np.zeros(5), pixels), expected, atol=1e-12)


def test_depth_to_points_inverts_projection_of_a_rectified_camera():
    camera = look_at([0.0, 1.0, 3.0], [0.0, 1.0, 0.0], intrinsics(64, 48, 50.0), 64, 48)
    depth = np.full((48, 64), 2.5)
    depth[:5] = 0.0  # invalid pixels give no point
    points = depth_to_points(depth, camera)
    assert len(points) == 43 * 64
    np.testing.assert_allclose(camera.project(points), pixel_grid(64, 48)[5 * 64 :], atol=1e-9)
    np.testing.assert_allclose(camera.world_to_camera(points)[:, 2], 2.5)
    with pytest.raises(ValueError, match="lens distortion"):
        depth_to_points(depth, wide_lens(64, 48))


def test_too_many_distortion_coefficients_are_refused():
    camera = Camera(K=intrinsics(64, 48, 50.0), dist=np.zeros(12), width=64, height=48)
    with pytest.raises(ValueError, match="12 distortion coefficients"):
        camera.project(np.array([[0.0, 0.0, 1.0]]))
