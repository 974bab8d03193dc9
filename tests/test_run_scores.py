"""The tiny run as it really runs, scored against the truth (smplxlite.scoring): its own ChArUco calibration, its
own masks and detections, and every gt/ folder out of reach while its stages ran (tests.workflow_runs.build_tiny_run:
a stage that read the truth would have failed the run). Each action must meet the goals that the stages' own tests
assert with the true cameras and masks; the thresholds name the test they come from."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smplxlite.body.model import load_body_model
from smplxlite.body_fit.fit import BodyFitSettings
from smplxlite.geometry import Camera
from smplxlite.scoring import Alignment, score_action, world_alignment

ACTIONS = ("greeting", "walking")


@pytest.fixture(scope="module")
def scores(tiny_run):
    """{action: (frame table, action row)} of the tiny run's s01."""
    model = load_body_model(tiny_run / "resources" / "body_models" / "anny" / "model.npz")
    calibration = tiny_run / "results" / "calibration" / "tiny_calibration" / "cameras.json"
    captures = tiny_run / "resources" / "captures" / "tiny" / "s01"
    return {
        action: score_action(tiny_run / "results", captures / action, calibration, model, samples=20_000)
        for action in ACTIONS
    }


@pytest.mark.slow
@pytest.mark.parametrize("action", ACTIONS)
def test_masks_depth_and_scans_of_the_run_meet_the_goals_of_their_stages(scores, action):
    frames, _ = scores[action]
    means = frames.mean(numeric_only=True)
    assert len(frames) == 3 and frames.notna().all().all(), frames.T
    # test_segmentation: mean IoU over cameras and frames
    assert means.rgb_iou >= 0.97, frames.rgb_iou
    assert means.ir_iou >= 0.88, frames.ir_iou
    # test_stereo_and_scan: median depth error under 10 mm, scan chamfer to the seen truth under 20 mm
    assert means.depth_median_mm < 10.0, frames.depth_median_mm
    assert means.scan_chamfer_seen_mm < 20.0, frames.scan_chamfer_seen_mm


@pytest.mark.slow
@pytest.mark.parametrize("action", ACTIONS)
def test_the_body_fit_and_lited_of_the_run_meet_their_goals(scores, action):
    frames, _ = scores[action]
    # test_body_fit (the fitting issue's goals), frame by frame
    assert (frames.fit_joint_mm <= 20.0).all(), frames.fit_joint_mm
    assert (frames.fit_vertex_mm <= 25.0).all(), frames.fit_vertex_mm
    # the fit's face keypoints within 1.5 x of the triangulated ones, that it was fitted to
    assert frames.fit_face_mm.mean() <= 1.5 * frames.triangulated_face_mm.mean(), frames[["fit_face_mm"]]
    # Lite-D folds no face of the face, hands or feet (test_lited)
    assert (frames[["face_flipped", "hands_flipped", "feet_flipped"]] == 0).all().all()


@pytest.mark.slow
@pytest.mark.parametrize("action", ACTIONS)
def test_the_fit_of_the_run_is_smoother_than_its_triangulated_keypoints(scores, action):
    _, row = scores[action]
    row = row.iloc[0]
    scale = BodyFitSettings().sigma_smooth * 1000
    if row.truth_acceleration > scale:
        # the tiny clip spreads an action over 3 frames: walking's true keypoints then accelerate by 270 mm per
        # frame squared, ten to a hundred times what walking filmed at 30 fps does, and far beyond the scale of the
        # fit's smoothness prior; the jitter goal is measured where frames are the capture's (benchmarks/sweep.py)
        pytest.skip(f"true accelerations {row.truth_acceleration:.0f} mm/frame^2, over sigma_smooth ({scale:.0f})")
    # test_body_fit's jitter goal: the acceleration that the truth does not have, lower in the fit
    assert row.jitter_fit < row.jitter_triangulated, row


def test_a_camera_moved_by_the_alignment_sees_the_truth_as_it_saw_the_calibrated_world():
    rng = np.random.default_rng(0)
    alignment = Alignment(Rotation.random(random_state=1).as_matrix(), rng.normal(size=3))
    camera = Camera(
        K=np.array([[500.0, 0, 200], [0, 500, 150], [0, 0, 1]]),
        R=Rotation.random(random_state=2).as_matrix(),
        t=rng.normal(size=3),
        width=400,
        height=300,
    )
    points = camera.centre + rng.normal(size=(20, 3)) + 3 * camera.R[2]  # in front of it
    np.testing.assert_allclose(
        alignment.camera(camera).project(alignment.points(points)), camera.project(points), atol=1e-9
    )
    # and the alignment of a moved rig is that move
    cameras = {
        name: Camera(K=camera.K, R=Rotation.random(random_state=k).as_matrix(), t=rng.normal(size=3))
        for k, name in enumerate("abcd")
    }
    found = world_alignment(cameras, {name: alignment.camera(c) for name, c in cameras.items()})
    np.testing.assert_allclose(found.rotation, alignment.rotation, atol=1e-9)
    np.testing.assert_allclose(found.translation, alignment.translation, atol=1e-9)
