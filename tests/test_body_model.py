"""The body model file, the SMPL-X converter (on random arrays with SMPL-X's keys and shapes), keypoints, regions."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from smplxlite.body import BodyModelError, load_body_model, save_body_model
from smplxlite.body.keypoints import FACE, KEYPOINT_NAMES, LEFT_HAND, NUM_KEYPOINTS, mirror_index
from smplxlite.body.regions import fibonacci_directions, hidden_vertices, read_region_file
from smplxlite.body.smplx import JOINT_NAMES, PARENTS, convert_smplx
from smplxlite.testing import random_smplx_arrays


@pytest.fixture(scope="module")
def converted(smplx_file):
    return convert_smplx(smplx_file, hidden_directions=6)


def test_smplx_conversion_keeps_arrays_in_model_layout(converted):
    source = random_smplx_arrays()
    assert converted.v_template.shape == (10475, 3) and converted.f.shape == (20908, 3)
    assert converted.shapedirs.shape == (10475, 3, 300) and converted.exprdirs.shape == (10475, 3, 100)
    assert np.array_equal(converted.exprdirs, source["shapedirs"][:, :, 300:])
    assert converted.posedirs.shape == (486, 3 * 10475)
    vertex, coordinate, feature = 1234, 2, 77
    assert converted.posedirs[feature, 3 * vertex + coordinate] == source["posedirs"][vertex, coordinate, feature]
    assert np.array_equal(converted.parents, PARENTS) and converted.parents[0] == -1
    assert len(converted.joint_names) == 55 and converted.joint_names[22] == "jaw"
    assert converted.meta["num_shape"] == 300 and converted.meta["num_expression"] == 100


def test_smplx_keypoint_regressor_rows(converted):
    regressor = converted.keypoint_regressor
    assert regressor.shape == (NUM_KEYPOINTS, 10475 + 55)
    assert np.allclose(regressor.sum(axis=1), 1.0)
    wrist = KEYPOINT_NAMES.index("left_hand_wrist")
    assert regressor[wrist, 10475 + list(JOINT_NAMES).index("left_wrist")] == 1.0
    assert regressor[KEYPOINT_NAMES.index("nose"), 9120] == 1.0
    source = random_smplx_arrays()
    first_face_point = FACE.start
    corners = source["f"][source["lmk_faces_idx"][0]]
    assert np.allclose(regressor[first_face_point, corners.astype(int)], source["lmk_bary_coords"][0], atol=1e-6)


def test_smplx_converter_rejects_wrong_files(tmp_path):
    arrays = random_smplx_arrays()
    arrays["weights"] = arrays["weights"][:, :54]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(BodyModelError, match=r"bad.npz: weights has shape \(10475, 54\), SMPL-X has \(10475, 55\)"):
        convert_smplx(tmp_path / "bad.npz")
    del arrays["ft"]
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(BodyModelError, match="missing ft"):
        convert_smplx(tmp_path / "bad.npz")
    with pytest.raises(BodyModelError, match="body_model.smplx.path"):
        convert_smplx(tmp_path / "SMPLX_MALE.npz")


def test_smplx_regions_from_user_file(smplx_file, tmp_path):
    (tmp_path / "regions.json").write_text(json.dumps({"eyeballs": [1, 2, 3], "nostrils": [10, 11]}))
    model = convert_smplx(smplx_file, regions_path=tmp_path / "regions.json")
    assert np.flatnonzero(model.region_mask("eyeballs")).tolist() == [1, 2, 3]
    assert model.region_mask("nostrils").sum() == 2 and model.region_mask("hidden").sum() == 0
    (tmp_path / "regions.json").write_text(json.dumps({"eyes": [1]}))
    with pytest.raises(BodyModelError, match="unknown region 'eyes'"):
        read_region_file(tmp_path / "regions.json", 100)


def test_model_file_validation_names_the_key(tmp_path, converted):
    broken = dataclasses.replace(converted, weights=converted.weights[:, :-1])
    with pytest.raises(BodyModelError, match=r"weights has shape \(10475, 54\), expected \(10475, 55\)"):
        save_body_model(tmp_path / "model.npz", broken)
    assert not (tmp_path / "model.npz").exists()
    save_body_model(tmp_path / "model.npz", converted)
    with np.load(tmp_path / "model.npz") as data:
        arrays = {key: data[key] for key in data.files if key != "regions"}
    np.savez(tmp_path / "partial.npz", **arrays)
    with pytest.raises(BodyModelError, match="partial.npz: missing keys regions"):
        load_body_model(tmp_path / "partial.npz")
    loaded = load_body_model(tmp_path / "model.npz")
    assert loaded.meta == converted.meta and list(loaded.region_names) == list(converted.region_names)


def sphere(radius, subdivisions=3):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh.create_sphere(radius=radius, resolution=20)
    return np.asarray(mesh.vertices), np.asarray(mesh.triangles)


def test_hidden_vertices_are_those_enclosed():
    outer_v, outer_f = sphere(1.0)
    inner_v, inner_f = sphere(0.5)
    vertices = np.concatenate([outer_v, inner_v])
    faces = np.concatenate([outer_f, inner_f + len(outer_v)])
    hidden = hidden_vertices(vertices, faces, directions=64)
    assert not hidden[: len(outer_v)].any() and hidden[len(outer_v) :].all()


def test_fibonacci_directions_cover_the_sphere():
    directions = fibonacci_directions(200)
    assert np.allclose(np.linalg.norm(directions, axis=1), 1.0)
    assert np.abs(directions.mean(axis=0)).max() < 0.01


def test_keypoint_order_and_mirror():
    assert NUM_KEYPOINTS == 118 and len(set(KEYPOINT_NAMES)) == 118
    mirror = mirror_index()
    assert np.array_equal(mirror[mirror], np.arange(118))
    assert KEYPOINT_NAMES[mirror[KEYPOINT_NAMES.index("right_shoulder")]] == "left_shoulder"
    assert KEYPOINT_NAMES[mirror[LEFT_HAND.start + 4]] == "right_hand_thumb_4"
    assert KEYPOINT_NAMES[mirror[FACE.start]] == "face_left_eyebrow_4"  # outer end of one brow to the other's
    assert mirror[KEYPOINT_NAMES.index("nose")] == KEYPOINT_NAMES.index("nose")


def test_anny_settings_from_config_fill_and_check_phenotype_ranges():
    from smplxlite.body.anny import DEFAULT_PHENOTYPE_RANGE, AnnyConversionSettings

    settings = AnnyConversionSettings.from_config(
        {"phenotype_range": {"age": [0.5, 0.6]}, "regressor_support": 300}, seed=7
    )
    assert (
        settings.phenotype_range["age"] == (0.5, 0.6)
        and settings.phenotype_range["height"] == DEFAULT_PHENOTYPE_RANGE["height"]
    )
    assert settings.seed == 7 and settings.regressor_support == 300
    with pytest.raises(ValueError, match="phenotype_range: 'age'"):
        AnnyConversionSettings.from_config({"phenotype_range": {"age": [0.8, 0.2]}})


def test_visibility_is_small_in_a_fold_and_half_on_a_convex_surface():
    import open3d as o3d

    from smplxlite.body.regions import visibility

    sphere = o3d.geometry.TriangleMesh.create_sphere(radius=0.1, resolution=20)
    seen = visibility(np.asarray(sphere.vertices), np.asarray(sphere.triangles), directions=200)
    # a vertex of a convex polyhedron is seen from its outer hemisphere and a little more (the faces lie inside)
    assert np.all((seen >= 0.45) & (seen < 0.62))
    # a small triangle midway in a 1 cm gap between two 40 cm plates: only rays within about 1.4 degrees of the
    # plates' plane reach it, a fraction of about sin(1.4 deg) = 0.025 of all directions
    plate = np.array([[-0.2, -0.2], [0.2, -0.2], [0.2, 0.2], [-0.2, 0.2]])
    vertices = np.concatenate(
        [
            np.c_[plate, np.zeros(4)],
            np.c_[plate, np.full(4, 0.01)],
            [[0, 0, 0.005], [0.001, 0, 0.005], [0, 0.001, 0.005]],
        ]
    )
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6], [8, 9, 10]])
    assert np.all(visibility(vertices, faces, directions=400)[8:] < 0.05)
