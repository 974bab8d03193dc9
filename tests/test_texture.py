"""Texture stages: the UV rasteriser and seam padding, atlases, blending and refinement against views of a known
surface colour, the PSNR/SSIM definitions, OBJ output that other tools read, and bad input."""

from __future__ import annotations

import logging

import numpy as np
import open3d as o3d
import pytest
import torch

from smplxlite.geometry import camera_rays
from smplxlite.io.meshes import Mesh, read_mesh, write_mesh
from smplxlite.mesh import (
    fill_holes,
    island_taps,
    pad_islands,
    per_triangle_atlas,
    rasterize_uv,
    texel_islands,
    uv_islands,
    uv_pixels,
)
from smplxlite.metrics import masked_psnr, masked_ssim
from smplxlite.render import RayScene, TexturedMesh
from smplxlite.testing import camera_ring
from smplxlite.texture import (
    TextureError,
    TextureSettings,
    View,
    build_atlas,
    mean_texture,
    split_views,
    texture_mesh,
)
from smplxlite.texture import atlas as atlas_module

CENTRE = np.array([0.0, 1.0, 0.0])


def colour_field(points: np.ndarray) -> np.ndarray:
    """A smooth colour pattern on 3D points (P, 3): what the cameras see of the test sphere, unlit."""
    x, y, z = (points - CENTRE).T
    return np.clip(
        np.stack(
            [
                0.5 + 0.3 * np.sin(12 * x) * np.cos(9 * y),
                0.45 + 0.3 * np.sin(10 * z + 4 * y),
                0.4 + 0.25 * np.cos(11 * y - 6 * x),
            ],
            1,
        ),
        0,
        1,
    )


@pytest.fixture(scope="module")
def sphere_views():
    """Views of an exact sphere (radius 0.3 m at hip height) painted with `colour_field`, from 8 cameras of a ring,
    with the image noise of the synthetic capture (0.01); and a coarse mesh of the sphere, 3 mm too large."""
    rng = np.random.default_rng(0)
    fine = o3d.geometry.TriangleMesh.create_sphere(0.3, 200)
    scene = RayScene()
    scene.add(np.asarray(fine.vertices) + CENTRE, np.asarray(fine.triangles))
    views = []
    for index, camera in enumerate(camera_ring(8, distortion=(0.0,) * 5)):
        origins, directions = camera_rays(camera)
        hits = scene.cast(origins, directions)
        image = np.zeros((len(origins), 3))
        points = origins[hits.hit] + hits.distance[hits.hit, None] * directions[hits.hit]
        image[hits.hit] = colour_field(points)
        image = np.clip(image + rng.normal(0, 0.01, image.shape), 0, 1).reshape(camera.height, camera.width, 3)
        views.append(
            View(f"cam{index}", camera, image.astype(np.float32), hits.hit.reshape(camera.height, camera.width))
        )
    coarse = o3d.geometry.TriangleMesh.create_sphere(0.303, 40)  # 3 mm too large, as a Poisson scan can be
    return views, np.asarray(coarse.vertices) + CENTRE, np.asarray(coarse.triangles)


def test_uv_raster_covers_a_layout_and_its_barycentrics_give_back_the_texel_centres():
    uvs = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    raster = rasterize_uv(uvs, np.array([[0, 1, 2], [0, 2, 3]]), 16)
    assert raster.covered.all()
    points = raster.surface_points(np.c_[uvs, np.zeros(4)], np.array([[0, 1, 2], [0, 2, 3]]))
    rows, columns = np.nonzero(raster.covered)
    np.testing.assert_allclose(points[:, 0], (columns + 0.5) / 16, atol=1e-6)
    np.testing.assert_allclose(points[:, 1], 1 - (rows + 0.5) / 16, atol=1e-6)  # row 0 at the top, v = 1


def test_island_taps_read_their_own_island_only_even_where_another_touches_it_in_uv():
    # two squares side by side in UV, a hundredth of a texel apart: one island each, though their texels touch
    gap = 0.5 + 1e-3 / 16
    uvs = np.array([[0, 0], [0.5, 0], [0.5, 1], [0, 1], [gap, 0], [1, 0], [1, 1], [gap, 1]], float)
    uv_faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    islands = uv_islands(uv_faces)
    assert len(set(islands[:4])) == 1 and len(set(islands[4:])) == 1 and islands[0] != islands[4]
    raster = rasterize_uv(uvs, uv_faces, 16)
    texel_island = texel_islands(raster, uv_faces, islands)
    assert (texel_island[:, :8] == islands[0]).all() and (texel_island[:, 8:] == islands[4]).all()
    # a map that is 0 on the left island and 1 on the right one, read at both islands' shared border
    value = (texel_island == islands[4]).astype(float).ravel()
    pixels = uv_pixels(np.array([[0.5, 0.3], [0.5, 0.3], [0.2, 0.4]]), 16)
    index, weight = island_taps(pixels, np.array([islands[0], islands[4], islands[0]]), texel_island)
    np.testing.assert_allclose(weight.sum(1), 1.0)
    np.testing.assert_allclose((value[index] * weight).sum(1), [0.0, 1.0, 0.0])
    # inside an island the taps are plain bilinear interpolation: a linear map is read back exactly
    columns = np.tile(np.arange(16.0), 16)
    index, weight = island_taps(uv_pixels(np.array([[0.2, 0.4]]), 16), islands[:1], texel_island)
    np.testing.assert_allclose((columns[index] * weight).sum(1), 0.2 * 16 - 0.5)
    # a point whose taps all lie on another island reads nothing
    _, weight = island_taps(uv_pixels(np.array([[0.9, 0.5]]), 16), islands[:1], texel_island)
    assert not weight.any()


def test_seam_padding_fills_rings_around_islands_and_stops_at_its_width():
    texture = np.zeros((20, 20, 3), np.float32)
    valid = np.zeros((20, 20), bool)
    valid[8:12, 8:12] = True
    texture[valid] = [0.2, 0.4, 0.6]
    padded = pad_islands(texture, valid, 2)
    np.testing.assert_allclose(padded[6:14, 6:14], np.broadcast_to([0.2, 0.4, 0.6], (8, 8, 3)), atol=1e-6)
    assert np.all(padded[:5] == 0) and np.all(padded[15:] == 0)


def test_hole_filling_leaves_no_background_inside_an_island():
    texture = np.zeros((10, 10, 3), np.float32)
    inside = np.ones((10, 10), bool)
    known = np.zeros((10, 10), bool)
    known[:, :3] = True
    texture[known] = 0.7
    filled = fill_holes(texture, known, inside)
    np.testing.assert_allclose(filled, 0.7, atol=1e-6)


def test_per_triangle_atlas_gives_every_face_its_own_texels():
    faces = np.arange(3 * 500).reshape(500, 3)
    uvs, uv_faces = per_triangle_atlas(faces, 256, gutter=1)
    assert uvs.min() >= 0 and uvs.max() <= 1 and uv_faces.shape == faces.shape
    raster = rasterize_uv(uvs, uv_faces, 256)
    assert len(np.unique(raster.face[raster.covered])) == len(faces)


def test_xatlas_keeps_the_face_order_and_a_failure_falls_back_to_the_per_triangle_atlas(monkeypatch, caplog):
    sphere = o3d.geometry.TriangleMesh.create_sphere(0.3, 20)
    vertices, faces = np.asarray(sphere.vertices), np.asarray(sphere.triangles)
    atlas = build_atlas(vertices, faces, 256, 2)
    assert atlas.method == "xatlas" and atlas.uv_faces.shape == faces.shape
    assert 0 <= atlas.uvs.min() and atlas.uvs.max() <= 1

    def fails(*args):
        raise RuntimeError("cannot chart")

    monkeypatch.setattr(atlas_module, "_xatlas", fails)
    with caplog.at_level(logging.WARNING):
        fallback = build_atlas(vertices, faces, 256, 2, where="frame 7")
    assert fallback.method == "per_triangle" and "frame 7" in caplog.text


def test_psnr_is_taken_over_the_union_of_the_masks_so_that_extra_or_missing_geometry_costs():
    plate = np.full((20, 20, 3), 0.2, np.float32)
    person = np.zeros((20, 20), bool)
    person[5:15, 5:15] = True
    captured = np.where(person[..., None], 0.5, plate)
    assert masked_psnr(captured, captured, person) == np.inf
    shifted = np.roll(person, 2, axis=1)  # the render is 2 columns off: 20 extra and 20 missing pixels
    composite = np.where(shifted[..., None], 0.5, plate)
    expected = 10 * np.log10(1 / (40 * 0.3**2 / 120))
    assert masked_psnr(composite, captured, shifted | person) == pytest.approx(expected)
    # a segmentation mask that misses a corner of the person costs nothing where the render is right
    eroded = person.copy()
    eroded[5:7, 5:7] = False
    assert masked_psnr(captured, captured, person | eroded) == np.inf
    zeroed = np.where(person[..., None], captured, 0.0)
    assert masked_ssim(zeroed, captured, person, person) == pytest.approx(1.0)
    assert masked_ssim(composite, captured, shifted, person) < 0.99


@pytest.fixture(scope="module")
def textured_sphere(sphere_views):
    views, vertices, faces = sphere_views
    atlas = build_atlas(vertices, faces, 256, 4)
    mesh = Mesh(vertices, faces, uvs=atlas.uvs, uv_faces=atlas.uv_faces)
    settings = TextureSettings(holdout_views=("cam3", "cam6"))
    training = [view for view in views if view.name not in settings.holdout_views]
    return texture_mesh(mesh, training, 256, settings, 30, True), views, settings


def test_refinement_pulls_a_too_large_scan_onto_the_silhouettes_and_raises_held_out_psnr(textured_sphere):
    from smplxlite.evaluation import mean_score, score_views

    frame, views, settings = textured_sphere
    mesh = frame.mesh
    refined = TexturedMesh.from_arrays(mesh.vertices, mesh.faces, mesh.uvs, mesh.uv_faces, mesh.texture)
    blended = TexturedMesh.from_arrays(frame.start_vertices, mesh.faces, mesh.uvs, mesh.uv_faces, frame.blend)
    held = [view for view in views if view.name in settings.holdout_views]
    training = [view for view in views if view.name not in settings.holdout_views]
    psnr = {
        (name, split): mean_score(score_views([textured], chosen), "psnr")
        for name, textured in (("refined", refined), ("blended", blended))
        for split, chosen in (("train", training), ("held", held))
    }
    assert psnr["refined", "train"] > psnr["blended", "train"] + 2.0, psnr
    assert psnr["refined", "held"] > psnr["blended", "held"] + 2.0, psnr
    assert mean_score(score_views([refined], held), "ssim") > 0.9
    radius_error = np.abs(np.linalg.norm(mesh.vertices - CENTRE, axis=1) - 0.3)
    assert radius_error.mean() < 0.0018  # from 3 mm; the moves are bounded by max_move = 2 mm
    assert frame.refinement.moves.max() <= settings.max_move + 1e-9


def test_a_textured_obj_opens_in_trimesh_and_open3d_with_its_texture(textured_sphere, tmp_path):
    import trimesh

    mesh = textured_sphere[0].mesh
    path = tmp_path / "000000.obj"
    write_mesh(path, mesh)
    assert (tmp_path / "000000.mtl").is_file() and (tmp_path / "000000.png").is_file()
    loaded = trimesh.load(path, process=False)
    assert loaded.visual.kind == "texture" and loaded.visual.material.image.size == (256, 256)
    assert len(loaded.faces) == len(mesh.faces)
    legacy = o3d.io.read_triangle_mesh(str(path), enable_post_processing=True)
    assert legacy.has_textures() and legacy.has_triangle_uvs() and len(legacy.triangles) == len(mesh.faces)
    assert read_mesh(path).texture.shape == (256, 256, 3)


def test_held_out_cameras_must_be_rig_cameras_and_leave_a_training_view():
    assert split_views(["a", "b", "c"], ("b",), "capture") == (["a", "c"], ["b"])
    with pytest.raises(TextureError, match="tele09"):
        split_views(["a", "b"], ("tele09",), "capture")
    with pytest.raises(TextureError, match="no view is left"):
        split_views(["a"], ("a",), "capture")


def test_the_mean_texture_averages_the_frames_that_saw_each_texel(tmp_path):
    from smplxlite.io.images import read_image, write_image

    for action, value in (("greeting", 0.2), ("walking", 0.6)):
        folder = tmp_path / action
        seen = np.zeros((8, 8), np.float32)
        seen[:, : 4 if action == "greeting" else 6] = 1
        write_image(folder / "000000.png", np.full((8, 8, 3), value, np.float32))
        write_image(folder / "000000_seen.png", seen)
    mean, mask = mean_texture([tmp_path / "greeting", tmp_path / "walking"], tmp_path / "avatar_data")
    np.testing.assert_allclose(mean[0, :4], 0.4, atol=1 / 255)
    np.testing.assert_allclose(mean[0, 4:6], 0.6, atol=1 / 255)
    assert not mask[:, 6:].any() and mask[:, :6].all()
    assert read_image(tmp_path / "avatar_data" / "uv_mask.png").shape[:2] == (8, 8)


@pytest.fixture(scope="module")
def sphere_capture(sphere_views, tmp_path_factory):
    """A capture folder of the sphere views (frames 0 and 1 alike), their masks as the segmentation stage writes
    them, a calibration, and a scan folder that holds frame 0 only."""
    import yaml

    from smplxlite.io.cameras import write_cameras_json
    from smplxlite.io.images import write_image
    from smplxlite.io.scans import write_scan

    views, vertices, faces = sphere_views
    root = tmp_path_factory.mktemp("sphere")
    capture, segmentation, scans = root / "capture", root / "segmentation", root / "scan"
    rig = {
        "name": "sphere",
        "cameras": [
            {"name": view.name, "role": "rgb", "width": view.camera.width, "height": view.camera.height}
            for view in views
        ],
        "stereo_pairs": [],
        "board": {
            "squares_x": 5,
            "squares_y": 4,
            "square_length": 0.1,
            "marker_length": 0.07,
            "dictionary": "DICT_4X4_50",
        },
    }
    capture.mkdir()
    (capture / "rig.yaml").write_text(yaml.safe_dump(rig))
    for view in views:
        write_image(capture / "background" / "rgb" / f"{view.name}.png", view.background)
        for frame in (0, 1):
            write_image(capture / "rgb" / view.name / f"{frame:06d}.png", view.image)
            mask = view.mask if (view.name, frame) != ("cam1", 0) else np.zeros_like(view.mask)
            write_image(segmentation / "rgb" / view.name / f"{frame:06d}.png", mask.astype(np.float32))
    write_cameras_json(root / "cameras.json", {view.name: view.camera for view in views})
    from smplxlite.mesh import vertex_normals

    write_scan(scans, 0, Mesh(vertices, faces, vertex_normals=vertex_normals(vertices, faces)))
    return root


def test_a_frame_without_a_scan_is_reported_and_an_empty_mask_view_left_out(sphere_capture, tmp_path, caplog):
    from smplxlite.texture import scan_texture_chunk

    root = sphere_capture
    settings = TextureSettings(holdout_views=("cam3",), scan_size=128, scan_iterations=2)
    with caplog.at_level(logging.WARNING):
        summary = scan_texture_chunk(
            root / "capture",
            root / "cameras.json",
            root / "segmentation",
            root / "scan",
            [0, 1],
            settings,
            tmp_path / "out",
        )
    assert list(summary.textured) == [True, False]
    assert "frame 1: no scan" in caplog.text and "frame 0: camera cam1: empty foreground mask" in caplog.text
    assert sorted(path.name for path in (tmp_path / "out").iterdir()) == [
        "000000.mtl",
        "000000.obj",
        "000000.png",
        "summary.tsv",
    ]


def test_a_camera_missing_from_the_calibration_is_named_and_nothing_is_written(sphere_capture, tmp_path):
    from smplxlite.io.cameras import CameraFileError, read_cameras_json, write_cameras_json
    from smplxlite.texture import scan_texture_chunk

    root = sphere_capture
    cameras = read_cameras_json(root / "cameras.json")
    del cameras["cam5"]
    write_cameras_json(tmp_path / "cameras.json", cameras)
    settings = TextureSettings(holdout_views=("cam3",), scan_size=128, scan_iterations=2)
    with pytest.raises(CameraFileError, match=r"cameras.json \(frame 0\): no calibration for camera\(s\) cam5"):
        scan_texture_chunk(
            root / "capture",
            tmp_path / "cameras.json",
            root / "segmentation",
            root / "scan",
            [0],
            settings,
            tmp_path / "out",
        )
    assert not (tmp_path / "out").exists()


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
def test_refinement_on_cuda_matches_cpu(sphere_views):
    from smplxlite.texture.refine import refine

    views, vertices, faces = sphere_views
    atlas = build_atlas(vertices, faces, 128, 4)
    texture = np.full((128, 128, 3), 0.5, np.float32)
    options = TextureSettings().refine_options(5)
    results = [
        refine(vertices, faces, atlas.uvs, atlas.uv_faces, texture, views[:4], options, device=device)
        for device in ("cpu", "cuda")
    ]
    np.testing.assert_allclose(results[0].texture, results[1].texture, atol=1e-3)
    np.testing.assert_allclose(results[0].vertices, results[1].vertices, atol=1e-5)


def test_a_frame_without_a_lited_fit_is_reported_and_gets_no_texture(sphere_capture, sphere_views, tmp_path, caplog):
    from smplxlite.io.lited import write_lited
    from smplxlite.texture import lited_texture_chunk

    _, vertices, faces = sphere_views
    atlas = build_atlas(vertices, faces, 128, 4)
    lited = tmp_path / "lited"
    write_lited(lited, 0, Mesh(vertices, faces, uvs=atlas.uvs, uv_faces=atlas.uv_faces), np.zeros_like(vertices))
    root = sphere_capture
    settings = TextureSettings(holdout_views=("cam3",), lite_size=128, lite_iterations=2)
    with caplog.at_level(logging.WARNING):
        summary = lited_texture_chunk(
            root / "capture", root / "cameras.json", root / "segmentation", lited, [0, 1], settings, tmp_path / "out"
        )
    assert list(summary.textured) == [True, False] and "frame 1: no Lite-D fit" in caplog.text
    assert (tmp_path / "out" / "000000_seen.png").is_file() and not (tmp_path / "out" / "000001.obj").exists()
