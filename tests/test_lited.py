"""Lite-D fits (App. C): the embedded graph, the two stages on the tiny capture's clothed truth as an ideal scan,
the stage's files, and bad input (a scan of the wrong frame, a partial scan, a frame without a scan)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch
from scipy import sparse

from smplxlite.body.lbs import LBS
from smplxlite.body.model import load_body_model
from smplxlite.io.body_fit import read_body_fit
from smplxlite.io.lited import read_lited
from smplxlite.io.meshes import Mesh, read_mesh
from smplxlite.lited import (
    LitedError,
    LitedSettings,
    _damped,
    _solve_positive_definite,
    embedded_graph,
    fit_lited,
    lited_chunk,
    part_masks,
    surface_changes,
)
from smplxlite.metrics import chamfer
from tests.conftest import TINY_FIT_FRAMES


@pytest.fixture(scope="module")
def start(tiny_fit, anny_model_file, anny_lite_file):
    """The Lite model posed with the tiny capture's body fit, frame 0, its rest mesh, and the outside of the clothed
    truth as an ideal scan: the truth's mesh has anny's topology, mouth cavity and eyeballs included, which no
    scanner sees, so the faces of the regions the Lite transfer removes are left out."""
    from smplxlite.body.lite import LiteSettings

    root, _, body_fit, fit = tiny_fit
    source = load_body_model(anny_model_file)
    inner = np.zeros(source.num_vertices, dtype=bool)
    for name in LiteSettings().regions:
        inner |= source.region_mask(name)
    lite = load_body_model(anny_lite_file)
    lbs = LBS(lite, torch.float64)
    tensor = lambda array: torch.tensor(np.asarray(array)[None], dtype=torch.float64)  # noqa: E731
    posed = lbs(
        betas=tensor(fit.betas),
        expression=tensor(fit.expression[0]),
        pose=tensor(fit.pose[0]),
        translation=tensor(fit.translation[0]),
    )
    truth = read_mesh(root / "gt" / "meshes" / "000000.ply")
    outside = Mesh(truth.vertices, truth.faces[~inner[truth.faces].any(1)])
    return lite, posed.vertices[0].numpy(), posed.v_shaped[0].numpy(), outside


@pytest.fixture(scope="module")
def graph(start):
    lite, _, rest, _ = start
    return embedded_graph(rest, lite.f.astype(np.int64))


def test_embedded_graph_follows_app_c(start, graph):
    lite, _, rest, _ = start
    weights = graph.weights
    np.testing.assert_allclose(np.asarray(weights.sum(1)).ravel(), 1.0, atol=1e-9)
    # nodes by connectivity with k = 2: no node lies within 2 edges of another
    faces = lite.f.astype(np.int64)
    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    adjacency = sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(lite.num_vertices,) * 2).tocsr()
    adjacency = ((adjacency + adjacency.T) > 0).astype(float)
    two_ring = ((adjacency + adjacency @ adjacency) > 0)[graph.nodes][:, graph.nodes].toarray()
    np.fill_diagonal(two_ring, False)
    assert not two_ring.any()
    assert 0.03 * lite.num_vertices < len(graph.nodes) < 0.2 * lite.num_vertices
    assert np.all(graph.radius > 0) and len(graph.edges) > len(graph.nodes)
    assert set(map(tuple, graph.edges.tolist())) == set(map(tuple, graph.edges[:, ::-1].tolist()))  # symmetric


def test_two_stages_fit_an_ideal_scan_within_the_goal(start, graph):
    lite, posed, _, truth = start
    faces = lite.f.astype(np.int64)
    result = fit_lited(posed, faces, graph, truth.vertices, truth.faces, LitedSettings())
    before = chamfer(Mesh(posed, faces), truth)["chamfer_mm"]
    after = chamfer(Mesh(result.vertices, faces), truth)["chamfer_mm"]
    # the goal: chamfer Lite-D to scan at most 1.5 mm (here the scan is the clothed truth itself)
    assert after <= 1.5, f"chamfer {after:.2f} mm (from {before:.2f})"
    changes = surface_changes(posed, result.vertices, faces, part_masks(lite))
    assert changes["face_flipped"] == changes["hands_flipped"] == changes["feet_flipped"] == 0
    assert result.matched > 0.85  # the ideal scan is open at the mouth and eyes, whose border bands give no match


def test_the_stage_writes_meshes_offsets_and_a_summary(tiny_fit, anny_lite_file, tmp_path):
    root, _, body_fit, _ = tiny_fit
    scans = tmp_path / "scans"
    scans.mkdir()
    shutil.copy(root / "gt" / "meshes" / "000000.ply", scans / "000000.ply")  # frame 1: no scan, nobody in view
    table = lited_chunk(
        scans, body_fit, anny_lite_file, TINY_FIT_FRAMES[:2], LitedSettings(correspondence_updates=3), tmp_path / "out"
    )
    assert list(table.fitted) == [True, False]
    assert (tmp_path / "out" / "000000.obj").is_file() and not (tmp_path / "out" / "000001.obj").exists()
    assert not (tmp_path / "out" / "000001_offsets.npy").exists()
    lite = load_body_model(anny_lite_file)
    mesh, offsets = read_lited(tmp_path / "out", 0)
    assert offsets.shape == (lite.num_vertices, 3) and offsets.dtype == np.float32
    # the Lite model's topology and UV layout, so that its textures attach
    np.testing.assert_array_equal(mesh.faces, lite.f)
    np.testing.assert_array_equal(mesh.uv_faces, lite.ft)
    np.testing.assert_allclose(mesh.uvs, lite.vt, atol=1e-6)
    # D of Eq. 4: the Lite-D mesh is LBS of v_shaped + D
    fitted = read_body_fit(body_fit / "fit.npz")
    lbs = LBS(lite, torch.float64)
    tensor = lambda array: torch.tensor(np.asarray(array)[None], dtype=torch.float64)  # noqa: E731
    output = lbs(
        betas=tensor(fitted.betas),
        expression=tensor(fitted.expression[0]),
        pose=tensor(fitted.pose[0]),
        translation=tensor(fitted.transl[0]),
    )
    reposed = lbs.repose(output.v_shaped + torch.tensor(offsets, dtype=torch.float64)[None], output)[0].numpy()
    np.testing.assert_allclose(reposed, mesh.vertices, atol=1e-4)  # float32 offsets


def test_a_scan_of_another_frame_stops_with_the_frame_named(tiny_fit, anny_lite_file, tmp_path):
    root, _, body_fit, _ = tiny_fit
    scans = tmp_path / "scans"
    scans.mkdir()
    truth = read_mesh(root / "gt" / "meshes" / "000000.ply")
    from smplxlite.io.meshes import write_mesh

    write_mesh(scans / "000000.ply", Mesh(truth.vertices + [0.6, 0.0, 0.3], truth.faces))  # somebody else, elsewhere
    with pytest.raises(LitedError, match="frame 0 .*far from the fit"):
        lited_chunk(scans, body_fit, anny_lite_file, [0], LitedSettings(), tmp_path / "out")


def test_a_partial_scan_fits_what_it_covers_and_leaves_the_rest_near_the_start(start, graph):
    lite, posed, _, truth = start
    faces = lite.f.astype(np.int64)
    height = truth.vertices[:, 1]
    keep = height[truth.faces].min(1) > np.percentile(height, 40)  # the legs not scanned
    partial = Mesh(truth.vertices, truth.faces[keep])
    result = fit_lited(posed, faces, graph, partial.vertices, partial.faces, LitedSettings())
    upper = posed[:, 1] > np.percentile(height, 55)
    lower = posed[:, 1] < np.percentile(height, 25)
    from smplxlite.metrics import point_to_surface

    assert np.median(point_to_surface(result.vertices[upper], partial)) < 0.002  # the scanned part is fitted
    moved = np.linalg.norm(result.vertices[lower] - posed[lower], axis=1)
    # the unscanned legs follow the embedded graph's regularisers (the documented fallback; the summary's matched
    # fraction flags such frames): no collapse onto the scan's edge, which pulled them by 0.57 m before closest
    # points in the scan's border band were refused
    assert np.percentile(moved, 95) < 0.2
    full = fit_lited(posed, faces, graph, truth.vertices, truth.faces, LitedSettings())
    assert result.matched < full.matched


def _skirt(truth: Mesh, legs: np.ndarray, rings: int = 12, segments: int = 64) -> tuple[Mesh, np.ndarray]:
    """`truth` with its thighs under a skirt: the leg faces from the top of the thighs down to the middle of the
    legs removed, and an elliptic tube (outward normals) around both legs there, 1 cm out at the top and flaring 15 cm
    per metre below it, like the sweep's s03. Returns the scan and the tube's vertices (P, 3)."""
    vertices, height = truth.vertices, truth.vertices[:, 1]
    top, hem = np.percentile(height[legs], 95), np.percentile(height[legs], 55)
    covered = legs & (height > hem) & (height < top)
    centre = vertices[legs & (height > hem - 0.02) & (height < top)][:, [0, 2]].mean(0)
    angles = np.linspace(0, 2 * np.pi, segments, endpoint=False)
    tube = []
    for level in np.linspace(top, hem, rings):
        near = vertices[legs & (np.abs(height - level) < 0.02)][:, [0, 2]]
        radii = np.abs(near - centre).max(0) + 0.01 + 0.15 * (top - level)
        ring = centre + radii * np.stack([np.cos(angles), np.sin(angles)], 1)
        tube.append(np.stack([ring[:, 0], np.full(segments, level), ring[:, 1]], 1))
    a = np.arange(rings - 1)[:, None] * segments + np.arange(segments)[None]
    b = np.arange(rings - 1)[:, None] * segments + (np.arange(segments)[None] + 1) % segments
    tube_faces = np.concatenate([np.stack([a, b, a + segments], -1), np.stack([b, b + segments, a + segments], -1)])
    faces = np.concatenate([truth.faces[~covered[truth.faces].all(1)], tube_faces.reshape(-1, 3) + len(vertices)])
    return Mesh(np.concatenate([vertices, *tube]), faces), np.concatenate(tube)


def test_a_skirt_is_fitted_by_the_scan_points_that_pull_the_mesh(start, graph, anny_model_file):
    """Under a skirt, the thighs' closest scan points are the legs below the hem, not the skirt a few cm out: the
    model-to-scan terms alone leave the skirt where it is (measured: its points 34.9 mm from the fit on average,
    chamfer 7.2 mm); the scan-to-model term pulls the mesh out to it (12.1 mm, 3.9 mm)."""
    from smplxlite.metrics import point_to_surface

    lite, posed, _, truth = start
    source = load_body_model(anny_model_file)
    names = [str(name) for name in source.joint_names]
    leg_joints = [index for index, name in enumerate(names) if name.startswith(("upperleg", "lowerleg"))]
    legs = np.isin(source.weights.argmax(1), leg_joints)
    scan, skirt = _skirt(truth, legs)
    faces = lite.f.astype(np.int64)
    result = fit_lited(posed, faces, graph, scan.vertices, scan.faces, LitedSettings())
    assert point_to_surface(skirt, Mesh(result.vertices, faces)).mean() < 0.02
    assert chamfer(Mesh(result.vertices, faces), scan)["chamfer_mm"] < 5.0
    changes = surface_changes(posed, result.vertices, faces, part_masks(lite))
    assert changes["face_flipped"] == changes["hands_flipped"] == changes["feet_flipped"] == 0


def test_a_step_along_what_the_data_barely_fix_is_held():
    # stage 1's Gauss-Newton matrix: a node that no edge joins and whose vertices find only a weak match has a
    # translation that the matrix barely fixes (the sweep's s02 eating: a node thrown 58 m); the damping's floor holds
    # it there, and the well-fixed unknowns step as before (undamped here: 10 m)
    hessian = sparse.diags([4.0, 2.0, 1e-13]).tocsr()
    gradient = np.array([-4.0, 2.0, 1e-8])
    step = _solve_positive_definite(_damped(hessian), -gradient)
    np.testing.assert_allclose(step[:2], [1.0, -1.0], rtol=1e-3)
    assert abs(step[2]) < 0.01


def test_settings_are_checked():
    with pytest.raises(LitedError, match="stages"):
        LitedSettings(stages="all")


def test_cotangent_weights_keep_a_linear_displacement_in_the_repair():
    """The repair interpolates displacements harmonically: with cotangent weights a displacement that varies
    linearly over a flat irregular patch comes out exact inside it (thin faces stay unturned), with uniform
    weights it does not."""
    from scipy.spatial import Delaunay

    from smplxlite.mesh import adjacency, cotangent_adjacency, harmonic

    rng = np.random.default_rng(0)
    flat = np.concatenate([rng.uniform(0, 1, (300, 2)), [[0, 0], [1, 0], [1, 1], [0, 1]]])
    triangulation = Delaunay(flat)
    vertices = np.column_stack([flat, np.zeros(len(flat))])
    faces = triangulation.simplices.astype(np.int64)
    linear = vertices @ np.array([[0.2, -0.3, 0.0], [0.5, 0.1, 0.0], [0.0, 0.0, 0.0]]).T
    free = np.ones(len(vertices), dtype=bool)
    free[np.unique(triangulation.convex_hull)] = False
    exact = harmonic(linear, cotangent_adjacency(vertices, faces), free)
    uniform = harmonic(linear, adjacency(faces, len(vertices)), free)
    assert np.abs(exact - linear).max() < 1e-9
    assert np.abs(uniform - linear).max() > 1e-3
