"""The open default body model converted from anny: shape space, joint regressor, posing, keypoints, regions.

Thresholds: the joint regressor targets of the foundation issue (median 0.5 mm, worst bone 5 mm on held-out
phenotypes); posing within 1 mm (the joint regressor's own error, a few hundredths of a millimetre at the neutral
body, moves the rotation centres; everything else is exact); anatomy checks with margins of a few millimetres
against the measured layout of a human face and hand.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from smplxlite.body import LBS, load_body_model, save_body_model
from smplxlite.body.anny import PHENOTYPES, AnnyConversionSettings, AnnyRest, load_anny, sample_phenotypes
from smplxlite.body.keypoints import KEYPOINT_NAMES

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def anny_model():
    return load_anny()


@pytest.fixture(scope="module")
def converted(anny_model_file):
    """The conversion that the pipeline uses (the tiny run's, default settings): the body model and its report."""
    return load_body_model(anny_model_file), json.loads(anny_model_file.with_name("conversion.json").read_text())


@pytest.fixture(scope="module")
def neutral_keypoints(converted):
    body, _ = converted
    joints = body.J_regressor @ body.v_template
    points = body.keypoint_regressor @ np.concatenate([body.v_template, joints])
    return {name: points[k] for k, name in enumerate(KEYPOINT_NAMES)}


def test_joint_regressor_reproduces_bone_heads_on_fresh_phenotypes(anny_model, converted):
    body, report = converted
    rng = np.random.default_rng(1234)  # phenotypes neither the fit nor the converter's own check has seen
    phenotypes, facial = sample_phenotypes(rng, 20), rng.random((20, body.num_expression))
    vertices, heads = AnnyRest(anny_model)(phenotypes, facial)
    error_mm = np.linalg.norm(np.einsum("kn,snc->skc", body.J_regressor, vertices) - heads, axis=2) * 1000
    assert np.median(error_mm) <= 0.5 and error_mm.max() <= 5.0
    assert (
        report["joint_regressor"]["held_out_median_mm"] <= 0.5 and report["joint_regressor"]["held_out_max_mm"] <= 5.0
    )
    assert np.allclose(body.J_regressor.sum(axis=1), 1.0, atol=1e-6)  # translating the body translates its joints


def test_template_is_anny_neutral_and_shape_space_reproduces_adults(anny_model, converted):
    body, report = converted
    vertices, _ = AnnyRest(anny_model)(np.full((1, len(PHENOTYPES)), 0.5))
    assert np.abs(body.v_template - vertices[0]).max() < 1e-7  # the model file keeps float32 (0.1 um)
    # 6 phenotype components and the residual components together: mean under 1 mm on held-out adult phenotypes
    assert body.num_shape == 6 + AnnyConversionSettings().residual_shape_components
    assert report["shape_space"]["full"]["mean_mm"] < 1.0 and report["shape_space"]["full"]["p95_mm"] < 5.0
    assert report["shape_space"]["linear"]["mean_mm"] > report["shape_space"]["full"]["mean_mm"]


def test_phenotype_components_point_the_expected_way(converted):
    body, _ = converted
    lbs = LBS(body, dtype=torch.float64)
    taller = torch.zeros(1, body.num_shape, dtype=torch.float64)
    taller[0, PHENOTYPES.index("height")] = 1.0
    heights = [float(np.ptp(lbs(betas=b).vertices[0, :, 1].numpy())) for b in (torch.zeros_like(taller), taller)]
    assert heights[1] > heights[0] + 0.05


def test_posing_matches_anny_skinning(converted):
    _, report = converted
    assert report["posing_max_mm"] < 1.0


def test_frame_is_y_up_facing_plus_z_with_left_at_plus_x(neutral_keypoints):
    k = neutral_keypoints
    assert k["nose"][1] > k["mid_hip"][1] > k["left_ankle"][1]
    assert k["left_shoulder"][0] > 0 > k["right_shoulder"][0]
    assert k["nose"][2] > k["left_ear"][2] and k["left_big_toe"][2] > k["left_heel"][2]


def test_body_keypoints_follow_anatomy(neutral_keypoints):
    k = neutral_keypoints
    for side in ("left", "right"):
        ankle, heel = k[f"{side}_ankle"], k[f"{side}_heel"]
        assert heel[2] < ankle[2] - 0.02 and heel[1] < ankle[1] - 0.02  # heel behind and below the ankle
        assert k[f"{side}_big_toe"][2] > ankle[2] + 0.1  # toes well in front
        assert abs(k[f"{side}_big_toe"][0]) < abs(k[f"{side}_small_toe"][0])  # big toe on the inner side
        assert k[f"{side}_shoulder"][1] > k[f"{side}_elbow"][1] > k[f"{side}_wrist"][1]
        assert k[f"{side}_hip"][1] > k[f"{side}_knee"][1] > ankle[1]
        assert k[f"{side}_ear"][2] < k[f"{side}_eye"][2] - 0.03  # ears behind the eyes
    assert k["nose"][2] > k["left_eye"][2] + 0.01 and k["nose"][1] < k["left_eye"][1]
    assert 0.05 < k["left_eye"][0] - k["right_eye"][0] < 0.08  # interpupillary distance
    assert k["neck"][1] > k["left_shoulder"][1] - 0.02 and k["neck"][1] < k["nose"][1]


def test_hand_keypoints_follow_anatomy(neutral_keypoints):
    k = neutral_keypoints
    for side in ("left", "right"):
        wrist, elbow = k[f"{side}_hand_wrist"], k[f"{side}_elbow"]
        assert np.allclose(wrist, k[f"{side}_wrist"])  # the hand's root is the body's wrist
        for finger in ("thumb", "index", "middle", "ring", "pinky"):
            chain = [wrist] + [k[f"{side}_hand_{finger}_{j}"] for j in (1, 2, 3, 4)]
            from_wrist = [np.linalg.norm(p - wrist) for p in chain]
            assert all(a < b for a, b in zip(from_wrist, from_wrist[1:])), finger  # joints run outwards to the tip
            assert np.linalg.norm(chain[4] - elbow) > np.linalg.norm(wrist - elbow) + 0.05
        palm = np.linalg.norm(k[f"{side}_hand_middle_1"] - wrist)
        assert 0.06 < palm < 0.12  # wrist at the root of the hand, a palm's length from the knuckles


def test_face_keypoints_follow_anatomy(neutral_keypoints):
    k = {name[5:]: point for name, point in neutral_keypoints.items() if name.startswith("face_")}
    for side in ("left", "right"):
        eye = np.array([k[f"{side}_eye_{j}"] for j in range(6)])
        brow = np.array([k[f"{side}_eyebrow_{j}"] for j in range(5)])
        assert brow[:, 1].min() > eye[:, 1].max() + 0.005  # brows above the eye
        assert np.all(np.diff(eye[[0, 1, 2, 3], 0]) > 0) and np.all(np.diff(brow[:, 0]) > 0)  # ordered left to right
        assert min(eye[1, 1], eye[2, 1]) > max(eye[4, 1], eye[5, 1])  # upper lid above the lower lid
        assert 0.015 < eye[3, 0] - eye[0, 0] < 0.04  # eye width
    assert k["left_eye_0"][0] > 0 > k["right_eye_3"][0]
    bridge = np.array([k[f"nose_bridge_{j}"] for j in range(4)])
    assert np.all(np.diff(bridge[:, 1]) < 0) and bridge[3, 2] > bridge[0, 2] + 0.01  # runs down and out to the tip
    bottom = np.array([k[f"nose_bottom_{j}"] for j in range(5)])
    assert np.all(np.diff(bottom[:, 0]) > 0) and bottom[:, 1].max() < bridge[3, 1]
    outer = np.array([k[f"outer_lip_{j}"] for j in range(12)])
    inner = np.array([k[f"inner_lip_{j}"] for j in range(8)])
    assert outer[3, 1] > inner[2, 1] >= inner[6, 1] - 0.002 and inner[6, 1] > outer[9, 1]  # upper lip over lower
    assert outer[0, 0] < inner[0, 0] and outer[6, 0] > inner[4, 0]  # outer corners beyond the inner ones
    assert outer[:, 1].max() < bottom[:, 1].min()  # mouth below the nose
    assert abs(outer[3, 0]) < 0.002 and abs(bridge[3, 0]) < 0.002  # on the midline


def test_face_keypoints_follow_expressions(converted):
    body, _ = converted
    lbs = LBS(body, dtype=torch.float64)
    names = body.meta["expression_components"]
    index = {name: k for k, name in enumerate(KEYPOINT_NAMES)}

    def face(expression: dict[str, float]) -> dict[str, np.ndarray]:
        coefficients = torch.zeros(1, body.num_expression, dtype=torch.float64)
        for name, value in expression.items():
            coefficients[0, names.index(name)] = value
        points = lbs.keypoints(lbs(expression=coefficients))[0].numpy()
        return {name[5:]: points[k] for name, k in index.items() if name.startswith("face_")}

    rest, open_mouth, blink = face({}), face({"jawOpen": 1.0}), face({"eyeBlinkLeft": 1.0})
    gap = lambda f: f["inner_lip_2"][1] - f["inner_lip_6"][1]  # noqa: E731
    assert gap(open_mouth) > gap(rest) + 0.01
    lid = lambda f, side: f[f"{side}_eye_1"][1] - f[f"{side}_eye_5"][1]  # noqa: E731
    assert lid(blink, "left") < 0.5 * lid(rest, "left") and lid(blink, "right") == pytest.approx(
        lid(rest, "right"), abs=1e-4
    )


def test_regions_label_cavities_and_folds(converted):
    body, _ = converted
    vertices = body.v_template
    heads = body.J_regressor @ vertices
    names = [str(n) for n in body.joint_names]
    eyeballs = vertices[body.region_mask("eyeballs")]
    for bone in ("eye.L", "eye.R"):
        near = np.linalg.norm(eyeballs - heads[names.index(bone)], axis=1) < 0.02
        assert near.sum() > 30  # each eyeball surrounds its eye bone
    nostrils = vertices[body.region_mask("nostrils")]
    assert (nostrils[:, 0] < 0).sum() > 5 and (nostrils[:, 0] > 0).sum() > 5
    eye_line = heads[names.index("eye.L"), 1]
    assert np.all(nostrils[:, 1] < eye_line - 0.02)
    lips_z = vertices[body.region_mask("mouth_cavity")][:, 2].max()
    tongue = vertices[body.region_mask("tongue")]
    assert len(tongue) > 50 and tongue[:, 2].max() <= lips_z + 1e-6
    seams = vertices[body.region_mask("toe_seams")]
    ankles_y = heads[names.index("foot.L"), 1]
    assert (seams[:, 0] < 0).sum() > 5 and (seams[:, 0] > 0).sum() > 5 and np.all(seams[:, 1] < ankles_y)
    assert body.region_mask("body").sum() > 0.85 * body.num_vertices


def test_model_file_round_trip_and_uvs(converted, tmp_path):
    body, _ = converted
    save_body_model(tmp_path / "model.npz", body)
    loaded = load_body_model(tmp_path / "model.npz")
    assert loaded.posedirs.shape == (0, 3 * body.num_vertices) and loaded.vt.min() >= 0 and loaded.vt.max() <= 1
    assert loaded.meta["source"].startswith("anny")
    output = LBS(loaded)(pose=torch.full((1, loaded.num_joints, 3), 0.05))
    assert torch.isfinite(output.vertices).all()
