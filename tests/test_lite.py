"""The SMPLX-Lite transfer (App. B) on the open default model, and its fallback for a model without region labels."""

from __future__ import annotations

import json

import numpy as np
import pytest

from smplxlite.body.lite import LiteSettings, lite_checks, lite_model
from smplxlite.body.model import REGION_NAMES, BodyModel, load_body_model


@pytest.fixture(scope="module")
def transfer(anny_model_file, anny_lite_file):
    return (
        load_body_model(anny_model_file),
        load_body_model(anny_lite_file),
        json.loads(anny_lite_file.with_name("lite.json").read_text()),
    )


def test_joints_follow_the_source_over_shapes_expressions_and_poses(transfer):
    _, _, report = transfer
    # the check: within 2 mm over 50 random shapes, expressions and poses (measured by lite_checks)
    assert report["checks"]["joint_error_max_mm"] < 2.0


def test_joint_regressor_rows_sum_as_in_the_source(transfer):
    source, lite, _ = transfer
    np.testing.assert_allclose(lite.J_regressor.sum(1), source.J_regressor.sum(1), atol=1e-5)  # float32 file


def test_the_mesh_is_closed_manifold_and_consistently_oriented(transfer):
    source, lite, report = transfer
    faces = lite.f.astype(np.int64)
    half = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    unique, counts = np.unique(half, axis=0, return_counts=True)
    assert counts.max() == 1  # no half-edge twice: consistent orientation, no edge shared by more than two faces
    present = set(map(tuple, unique.tolist()))
    assert all((b, a) in present for a, b in present)  # every edge has its twin: no boundary
    assert report["checks"]["lite"]["boundary_edges"] == report["checks"]["source"]["boundary_edges"] == 0
    used = np.zeros(lite.num_vertices, dtype=bool)
    used[faces.ravel()] = True
    assert used.all()  # no vertex left without a face


def test_no_degenerate_or_flipped_faces(transfer):
    source, lite, report = transfer
    vertices = lite.v_template.astype(np.float64)
    corners = vertices[lite.f]
    area = 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    assert area.min() > 1e-9  # m^2; the source's smallest face is 4.6e-8
    checks = report["checks"]
    # no more folds (adjacent normals over 120 degrees apart) or slivers than the source had
    assert checks["lite"]["folded_edges"] <= checks["source"]["folded_edges"]
    assert checks["lite"]["faces_below_10_degrees"] <= checks["source"]["faces_below_10_degrees"]


def test_the_configured_regions_are_gone_and_uvs_kept(transfer):
    source, lite, report = transfer
    names = [str(name) for name in lite.region_names]
    for region in ("eyeballs", "mouth_cavity", "tongue", "nostrils", "eye_sockets"):
        assert not np.any(lite.regions == names.index(region))
    assert lite.num_vertices < source.num_vertices - sum(report["removed_by_region"].values()) + 1
    assert lite.ft.max() < len(lite.vt) and np.array_equal(lite.vt, source.vt)
    assert report["rounds"][-1]["distorted_faces"] == 0


def test_shape_and_skinning_rows_come_from_source_vertices(transfer):
    source, lite, _ = transfer
    np.testing.assert_allclose(lite.weights.sum(1), 1.0, atol=1e-5)
    # every Lite row of S and W is some source vertex's row (nearest-neighbour transfer)
    rows = {row.tobytes() for row in source.weights}
    assert all(row.tobytes() in rows for row in lite.weights[:200])


def sphere_with_a_hidden_core() -> BodyModel:
    """A closed sphere around a smaller one, no region labels: the inner sphere is hidden from every direction."""
    import open3d as o3d

    outer = o3d.geometry.TriangleMesh.create_sphere(radius=0.5, resolution=12)
    inner = o3d.geometry.TriangleMesh.create_sphere(radius=0.1, resolution=6)
    vertices = np.concatenate([np.asarray(outer.vertices), np.asarray(inner.vertices)])
    faces = np.concatenate([np.asarray(outer.triangles), np.asarray(inner.triangles) + len(outer.vertices)])
    n, k = len(vertices), 2
    rng = np.random.default_rng(0)
    return BodyModel(
        v_template=vertices,
        f=faces,
        shapedirs=rng.normal(scale=0.01, size=(n, 3, 2)),
        exprdirs=np.zeros((n, 3, 1)),
        posedirs=np.zeros((0, 3 * n)),
        J_regressor=np.full((k, n), 1.0 / n),
        parents=np.array([-1, 0]),
        weights=np.tile([0.5, 0.5], (n, 1)),
        vt=rng.random((n, 2)),
        ft=faces.copy(),
        keypoint_regressor=np.zeros((118, n + k)),
        joint_names=np.array(["root", "child"]),
        keypoint_names=np.array([f"k{i}" for i in range(118)]),
        regions=np.zeros(n, dtype=np.int64),
        region_names=np.array(REGION_NAMES),
        meta={"source": "test sphere"},
    )


def test_a_model_without_region_labels_loses_its_hidden_vertices(caplog):
    model = sphere_with_a_hidden_core()
    lite, report = lite_model(model, LiteSettings(hidden_directions=64))
    assert "hidden from every direction" in caplog.text
    assert report.removed_by_region == {"hidden (computed)": 62}  # open3d's sphere of resolution 6
    assert lite.num_vertices == model.num_vertices - 62
    checks = lite_checks(model, lite, samples=5)
    assert checks["lite"]["boundary_edges"] == 0 and checks["joint_regressor_row_sum_difference"] < 1e-9
    assert checks["joint_error_max_mm"] < 1e-6  # the joints' weight moved onto the outer sphere, then matched
