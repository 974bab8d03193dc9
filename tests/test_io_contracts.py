"""The file contracts between stages (docs/architecture.md, 7.9): each writer's output read back by its reader and
by the tools of the field that the layout is meant for."""

from __future__ import annotations

import zipfile

import numpy as np
import OpenImageIO as oiio
import pytest

from smplxlite.geometry import Camera
from smplxlite.io.body_fit import SMPLX_POSE_PARTS, BodyFitFile, BodyFitFileError, read_body_fit, write_body_fit
from smplxlite.io.depth import (
    DepthFileError,
    depth_path,
    read_depth,
    read_rectified_cameras,
    write_depth,
    write_rectified_cameras,
)
from smplxlite.io.images import write_image
from smplxlite.io.lited import LitedFileError, read_lited, write_lited
from smplxlite.io.meshes import Mesh
from smplxlite.io.scans import ScanFileError, has_scan, read_scan, scan_path, write_scan
from smplxlite.io.tables import TABLES, TableFileError, read_summary, summary_path, write_summary

# -- depth folders (stereo -> scan) ------------------------------------------------------------------------------


def test_depth_round_trip_in_one_exr_with_named_channels(tmp_path):
    rng = np.random.default_rng(0)
    depth = rng.uniform(1.5, 3.5, (30, 40)).astype(np.float32)
    depth[:5] = 0.0
    confidence = rng.random((30, 40)).astype(np.float32)
    path = write_depth(tmp_path, "ir00a", 12, depth, confidence)
    assert path == tmp_path / "ir00a" / "000012_depth.exr" == depth_path(tmp_path, "ir00a", 12)
    read_back, confidence_back = read_depth(tmp_path, "ir00a", 12)
    assert read_back.dtype == np.float32 and np.array_equal(read_back, depth)  # float32, lossless (zip)
    assert np.array_equal(confidence_back, confidence)
    reader = oiio.ImageInput.open(str(path))
    spec = reader.spec()
    reader.close()
    assert list(spec.channelnames) == ["Z", "confidence"] and spec.z_channel == 0
    assert spec.format == oiio.TypeDesc("float") and spec.get_string_attribute("compression") == "zip"
    assert (spec.width, spec.height) == (40, 30)


def test_depth_errors_name_the_file_camera_and_frame(tmp_path):
    with pytest.raises(DepthFileError, match=r"000003_depth.exr \(camera ir01a, frame 3\): no depth file"):
        read_depth(tmp_path, "ir01a", 3)
    write_image(depth_path(tmp_path, "ir01a", 3), np.zeros((4, 5, 1), dtype=np.float32))  # an unnamed channel
    with pytest.raises(DepthFileError, match=r"camera ir01a, frame 3\): no channel Z, confidence"):
        read_depth(tmp_path, "ir01a", 3)
    with pytest.raises(DepthFileError, match="camera ir01a, frame 3: depth and confidence"):
        write_depth(tmp_path, "ir01a", 3, np.zeros((4, 5)), np.zeros((5, 4)))


def test_rectified_cameras_round_trip_and_refuse_distortion(tmp_path):
    K = np.array([[300.0, 0, 159.5], [0, 300, 119.5], [0, 0, 1]])
    cameras = {"ir00a": Camera(K=K, t=[0.1, 0.0, 0.0], width=320, height=240, role="ir")}
    write_rectified_cameras(tmp_path, cameras)
    assert (tmp_path / "rectified.json").is_file()
    loaded = read_rectified_cameras(tmp_path)
    assert list(loaded) == ["ir00a"] and np.allclose(loaded["ir00a"].K, K)
    assert np.allclose(loaded["ir00a"].t, [0.1, 0, 0])
    with pytest.raises(DepthFileError, match="ir00b has lens distortion"):
        write_rectified_cameras(tmp_path, {"ir00b": Camera(K=K, dist=[0.1, 0, 0, 0, 0], width=320, height=240)})


# -- the body fit file (body_fit -> lited, benchmarks) -------------------------------------------------------------


@pytest.fixture(scope="module")
def smplx_model(smplx_file):
    from smplxlite.body.smplx import convert_smplx

    return convert_smplx(smplx_file, hidden_directions=6)


def random_fit(model, frames, seed=0, pose_scale=0.6) -> BodyFitFile:
    rng = np.random.default_rng(seed)
    count = len(frames)
    return BodyFitFile(
        frames=np.asarray(frames),
        betas=rng.normal(size=model.num_shape),
        pose=rng.normal(scale=pose_scale, size=(count, model.num_joints, 3)),
        transl=rng.normal(scale=0.5, size=(count, 3)) + [0.0, 0.0, 3.0],
        expression=rng.normal(size=(count, model.num_expression)),
        keypoints=rng.normal(size=(count, 118, 3)),
        model=str(model.meta["source"]),
        joint_names=model.joint_names,
    )


def test_body_fit_round_trip_of_a_model_other_than_smplx(tmp_path, chain_model):
    fit = random_fit(chain_model, [4, 5, 6])
    write_body_fit(tmp_path / "fit.npz", fit)
    with zipfile.ZipFile(tmp_path / "fit.npz") as archive:  # compressed
        assert {info.compress_type for info in archive.infolist()} == {zipfile.ZIP_DEFLATED}
    with np.load(tmp_path / "fit.npz", allow_pickle=False) as data:
        assert sorted(data.files) == sorted(
            ["frames", "model", "joint_names", "pose", "global_orient", "transl", "betas", "expression", "keypoints"]
        )
        assert data["betas"].shape == (1, chain_model.num_shape) and data["pose"].dtype == np.float32
        assert data["frames"].dtype == np.int32 and str(data["model"]) == "test chain"
        np.testing.assert_array_equal(data["global_orient"], data["pose"][:, 0])
    read = read_body_fit(tmp_path / "fit.npz")
    assert not read.is_smplx and read.model == "test chain" and list(read.frames) == [4, 5, 6]
    assert list(read.joint_names) == [str(name) for name in chain_model.joint_names]
    for key in ("betas", "pose", "transl", "expression", "keypoints"):
        np.testing.assert_allclose(getattr(read, key), getattr(fit, key), rtol=1e-6, atol=1e-6)  # float32
    assert read.index(5) == 1
    with pytest.raises(BodyFitFileError, match="no body fit for frame 7"):
        read.index(7)


def test_body_fit_errors_name_the_file_and_key(tmp_path, chain_model):
    fit = random_fit(chain_model, [0, 1])
    fit.transl = fit.transl[:1]
    with pytest.raises(BodyFitFileError, match=r"fit.npz: transl has shape \(1, 3\), expected \(2, 3\)"):
        write_body_fit(tmp_path / "fit.npz", fit)
    assert not (tmp_path / "fit.npz").exists()
    np.savez(
        tmp_path / "old.npz", frames=[0], betas=np.zeros(3), pose=np.zeros((1, 4, 3)), translation=np.zeros((1, 3))
    )
    with pytest.raises(BodyFitFileError, match="old.npz: missing keys model, joint_names, global_orient, transl"):
        read_body_fit(tmp_path / "old.npz")


def test_an_smplx_fit_poses_smplx_SMPLX_like_our_lbs(tmp_path, smplx_file, smplx_model):
    """The smplx package loads the SMPL-X-shaped file and the fit's smplx-named arrays and gives our vertices."""
    import smplx
    import torch

    from smplxlite.body.lbs import LBS

    fit = random_fit(smplx_model, [10, 11, 12], seed=1)
    write_body_fit(tmp_path / "fit.npz", fit)
    with np.load(tmp_path / "fit.npz", allow_pickle=False) as data:
        arrays = {key: data[key] for key in data.files}
    frames = len(fit.frames)
    expected = {"global_orient": 3, "body_pose": 63, "jaw_pose": 3, "leye_pose": 3, "reye_pose": 3}
    expected |= {"left_hand_pose": 45, "right_hand_pose": 45, "transl": 3, "expression": 100}
    for key, width in expected.items():
        assert arrays[key].shape == (frames, width), key
    assert arrays["betas"].shape == (1, 300) and read_body_fit(tmp_path / "fit.npz").is_smplx
    body = smplx.SMPLX(
        model_path=str(smplx_file),
        use_pca=False,
        flat_hand_mean=True,
        num_betas=300,
        num_expression_coeffs=100,
        use_face_contour=False,
        batch_size=frames,
        dtype=torch.float64,
    )
    names = ("betas", "expression", "transl", *SMPLX_POSE_PARTS)
    output = body(**{key: torch.as_tensor(arrays[key], dtype=torch.float64) for key in names})
    read = read_body_fit(tmp_path / "fit.npz")
    tensor = lambda array: torch.as_tensor(np.asarray(array), dtype=torch.float64)  # noqa: E731
    ours = LBS(smplx_model, dtype=torch.float64)(
        betas=tensor(read.betas)[None].expand(frames, -1),
        expression=tensor(read.expression),
        pose=tensor(read.pose),
        translation=tensor(read.transl),
    )
    assert output.vertices.shape == ours.vertices.shape == (frames, 10475, 3)
    assert (output.vertices - ours.vertices).abs().max() < 1e-5
    # the root joint (pelvis) is where both rotate the body: the same point after posing
    assert (output.joints[:, 0] - ours.joints[:, 0]).abs().max() < 1e-5


# -- Lite-D folders (lited) ----------------------------------------------------------------------------------------


def lited_mesh(seed=0):
    """A small mesh with UV wedges that differ from its vertices (a seam): 6 vertices, 4 faces, 8 texture vertices."""
    rng = np.random.default_rng(seed)
    vertices = rng.normal(size=(6, 3))
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]])
    uvs = rng.random((8, 2))
    uv_faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7]])
    return Mesh(vertices, faces, uvs=uvs, uv_faces=uv_faces)


def test_lited_round_trip_keeps_vertices_uv_wedges_and_offsets(tmp_path):
    mesh = lited_mesh()
    offsets = np.random.default_rng(1).normal(scale=0.01, size=(6, 3))
    write_lited(tmp_path, 7, mesh, offsets)
    assert sorted(path.name for path in tmp_path.iterdir()) == ["000007.obj", "000007_offsets.npy"]
    read, read_offsets = read_lited(tmp_path, 7)
    np.testing.assert_allclose(read.vertices, mesh.vertices, rtol=1e-6, atol=1e-7)  # 7 significant digits
    np.testing.assert_array_equal(read.faces, mesh.faces)
    np.testing.assert_allclose(read.uvs, mesh.uvs, atol=1e-7)
    np.testing.assert_array_equal(read.uv_faces, mesh.uv_faces)
    assert read_offsets.dtype == np.float32 and np.allclose(read_offsets, offsets, atol=1e-8)
    lines = (tmp_path / "000007.obj").read_text().splitlines()
    assert sum(line.startswith("v ") for line in lines) == 6 and sum(line.startswith("vt ") for line in lines) == 8
    assert "f 1/5 4/6 5/7" in lines  # 1-based vertex/texture-vertex ids per corner


def test_lited_obj_is_read_with_its_uvs_by_trimesh_and_open3d(tmp_path):
    import open3d as o3d
    import trimesh

    mesh = lited_mesh()
    write_lited(tmp_path, 0, mesh, np.zeros((6, 3)))
    path = str(tmp_path / "000000.obj")
    wedge_uvs = mesh.uvs[mesh.uv_faces]  # (F, 3, 2)
    # trimesh splits vertices where a vertex has several UVs: compare per face corner
    loaded = trimesh.load(path, process=False)
    assert len(loaded.faces) == 4 and loaded.visual.uv is not None
    np.testing.assert_allclose(loaded.vertices[loaded.faces], mesh.vertices[mesh.faces], atol=1e-6)
    np.testing.assert_allclose(loaded.visual.uv[loaded.faces], wedge_uvs, atol=1e-6)
    legacy = o3d.io.read_triangle_mesh(path)
    assert legacy.has_triangle_uvs() and len(legacy.triangles) == 4
    triangles = np.asarray(legacy.triangles)
    np.testing.assert_allclose(np.asarray(legacy.vertices)[triangles], mesh.vertices[mesh.faces], atol=1e-6)
    np.testing.assert_allclose(np.asarray(legacy.triangle_uvs).reshape(4, 3, 2), wedge_uvs, atol=1e-6)


def test_lited_errors_name_the_file_and_frame(tmp_path):
    mesh = lited_mesh()
    with pytest.raises(LitedFileError, match="000003_offsets.npy: frame 3: offsets"):
        write_lited(tmp_path, 3, mesh, np.zeros((5, 3)))
    with pytest.raises(LitedFileError, match="000003.obj: frame 3: the Lite-D mesh needs the Lite model's UVs"):
        write_lited(tmp_path, 3, Mesh(mesh.vertices, mesh.faces), np.zeros((6, 3)))
    with pytest.raises(LitedFileError, match="frame 3: .*000003.obj: file not found"):
        read_lited(tmp_path, 3)


# -- scan folders (scan -> lited, benchmarks) ----------------------------------------------------------------------


def test_scan_round_trip_keeps_vertices_faces_and_normals_in_a_binary_ply(tmp_path):
    rng = np.random.default_rng(2)
    normals = rng.normal(size=(6, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    mesh = Mesh(rng.normal(size=(6, 3)), lited_mesh().faces, vertex_normals=normals)
    path = write_scan(tmp_path, 5, mesh)
    assert path == scan_path(tmp_path, 5) == tmp_path / "000005.ply" and has_scan(tmp_path, 5)
    assert not has_scan(tmp_path, 6)
    header = path.read_bytes().split(b"end_header")[0].decode()
    assert "format binary_little_endian 1.0" in header and "property double nx" in header
    assert "property list uchar uint vertex_indices" in header
    read = read_scan(tmp_path, 5)
    np.testing.assert_array_equal(read.vertices, mesh.vertices)  # doubles, lossless
    np.testing.assert_array_equal(read.faces, mesh.faces)
    np.testing.assert_allclose(read.vertex_normals, mesh.vertex_normals, atol=1e-12)
    with pytest.raises(ScanFileError, match="frame 6: .*000006.ply: file not found"):
        read_scan(tmp_path, 6)
    with pytest.raises(ScanFileError, match="000007.ply: frame 7: a scan carries vertex normals"):
        write_scan(tmp_path, 7, Mesh(mesh.vertices, mesh.faces))


# -- the stages' tables (every stage -> the run summary) ------------------------------------------------------------

TABLE_ROWS = {
    "segmentation": [
        {"role": "rgb", "camera": "001", "frame": 0, "foreground": 0.25, "empty": False},
        {"role": "ir", "camera": "NA", "frame": 0, "foreground": 0.0, "empty": True},
    ],
    "scan": [
        {
            "frame": 0,
            "points": 51234,
            "vertices": 20001,
            "faces": 40000,
            "holes": 2,
            "largest_hole_mm": 61.5,
            "holes_over_max": 1,
            "dropped_components": 3,
            "dropped_area_cm2": 12.25,
            "status": "ok",
        },
        {
            "frame": 1,
            "points": 3,
            "vertices": 0,
            "faces": 0,
            "holes": 0,
            "largest_hole_mm": 0.0,
            "holes_over_max": 0,
            "status": "empty",
        },
    ],
    "triangulation": [
        {
            "frame": 4,
            "body_found": 25,
            "left_hand_found": 21,
            "right_hand_found": 20,
            "face_found": 51,
            "mean_inlier_views": 3.25,
            "mean_error_px": 0.8123456789,
            "hypotheses": 1180,
        },
    ],
    "body_fit": [
        {
            "frame": 4,
            "body_keypoints": 25,
            "body_distance_mm": 9.5,
            "hands_keypoints": 42,
            "hands_distance_mm": 7.25,
            "face_keypoints": 0,
            "face_distance_mm": float("nan"),
        },
    ],
    "body_fit_stages": [
        {"stage": "shape", "start": 1.5, "end": 0.25, "evaluations": 31, "seconds": 0.125},
        {"stage": "refine", "start": 0.2, "end": 0.1, "evaluations": 12, "seconds": 2.5},
    ],
    "lited": [
        {
            "frame": 0,
            "fitted": True,
            "chamfer_mm": 2.5,
            "accuracy_mm": 2.0,
            "completeness_mm": 3.0,
            "fscore_5mm": 0.95,
            "start_chamfer_mm": 9.0,
            "matched": 0.875,
            "stage1_s": 12.5,
            "stage2_s": 3.25,
        }
        | {f"{part}_flipped": 1 for part in ("face", "hands", "feet", "body")}
        | {f"{part}_distortion": 0.0625 for part in ("face", "hands", "feet", "body")},
        {"frame": 1, "fitted": False},
    ],
    "scan_texture": [
        {
            "frame": 0,
            "textured": True,
            "atlas": "xatlas",
            "atlas_s": 1.5,
            "iterations": 40,
            "blend_s": 2.25,
            "refine_s": 8.5,
            "seconds": 14.0,
            "photometric_start": 0.0018,
            "photometric": 0.00033,
            "train_psnr_blend": 24.5,
            "train_psnr": 26.25,
            "train_ssim": 0.9375,
            "holdout_psnr": 24.0,
            "holdout_ssim": 0.85,
            "mean_move_mm": 1.0,
            "max_move_mm": 2.0,
        },
        {"frame": 1, "textured": False},
    ],
    "lited_texture": [
        {"frame": 2, "textured": True, "iterations": 40, "seconds": 9.5, "train_psnr": 25.5, "holdout_psnr": 24.75},
    ],
    "evaluation_views": [
        {"frame": 0, "model": "scan", "camera": "001", "lens": "standard", "split": "train", "psnr": 26.5, "ssim": 0.9},
        {"frame": 0, "model": "lited", "camera": "tele01", "lens": "telephoto", "split": "holdout", "psnr": 24.25},
    ],
    "evaluation_geometry": [{"frame": 0, "chamfer_mm": 2.25, "accuracy_mm": 2.0, "completeness_mm": 2.5}],
    "avatar_training": [
        {
            "step": 0,
            "epoch": 0,
            "lr": 0.0005,
            "loss": 0.39,
            "geometry": 0.2,
            "laplacian": 0.006,
            "texture": 0.0007,
            "kl": 0.5,
            "kl_raw": 0.01,
            "seconds": 0.06,
        },
        {
            "step": 1,
            "epoch": 0,
            "lr": 0.0005,
            "loss": 0.38,
            "geometry": 0.2,
            "laplacian": 0.006,
            "texture": 0.0006,
            "kl": 0.5,
            "kl_raw": 0.01,
            "image": 0.002,
            "mask": 0.5,
            "seconds": 0.2,
        },
    ],
    "avatar_latent": [{"epoch": 0, "dimension": 3, "kl": 0.02, "mu_variance": 0.0001, "active": False}],
    "avatar_views": [
        {
            "action": "walking",
            "actions": "test",
            "frame": 2,
            "mode": "driving",
            "camera": "tele01",
            "lens": "telephoto",
            "split": "holdout",
            "psnr": 21.5,
            "ssim": 0.8,
        },
    ],
    "avatar_geometry": [{"action": "walking", "actions": "test", "frame": 2, "mode": "naive", "chamfer_mm": 4.5}],
}


@pytest.mark.parametrize("table", sorted(TABLES))
def test_every_table_reads_back_what_was_written(tmp_path, table):
    import pandas as pd

    assert set(TABLE_ROWS) == set(TABLES)
    written = write_summary(tmp_path, table, TABLE_ROWS[table])
    path = summary_path(tmp_path, table)
    assert path.name == TABLES[table].file
    assert path.read_text().splitlines()[0].split("\t") == list(TABLES[table].columns)
    read = read_summary(tmp_path, table)
    assert list(read.columns) == list(TABLES[table].columns) and len(read) == len(TABLE_ROWS[table])
    pd.testing.assert_frame_equal(read, written, check_dtype=False)
    if table == "lited":  # booleans as True / False, a value a row lacks as an empty field
        assert path.read_text().splitlines()[2].startswith("1\tFalse\t\t\t")


def test_tables_keep_text_as_text_and_name_bad_columns(tmp_path):
    write_summary(tmp_path, "segmentation", TABLE_ROWS["segmentation"])
    read = read_summary(tmp_path, "segmentation")
    assert list(read["camera"]) == ["001", "NA"] and list(read["empty"]) == [False, True]
    with pytest.raises(TableFileError, match="summary.tsv: columns colour are not in the scan table"):
        write_summary(tmp_path, "scan", [{"frame": 0, "colour": "red"}])
    (tmp_path / "summary.tsv").write_text("frame\tpoints\n0\t12\n")
    with pytest.raises(TableFileError, match="summary.tsv: the scan table lacks columns vertices, faces"):
        read_summary(tmp_path, "scan")
    with pytest.raises(TableFileError, match="stages.tsv: body_fit_stages table not found"):
        read_summary(tmp_path, "body_fit_stages")
