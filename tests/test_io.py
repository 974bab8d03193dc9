"""Round trips and error messages of smplxlite.io: cameras, images, meshes, atomic writes."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from smplxlite.geometry import Camera
from smplxlite.io import (
    CameraFileError,
    ImageFileError,
    Mesh,
    MeshFileError,
    atomic_path,
    read_cameras_json,
    read_easymocap,
    read_image,
    read_mesh,
    write_cameras_json,
    write_easymocap,
    write_image,
    write_mesh,
)


def random_cameras(count=3, seed=0):
    rng = np.random.default_rng(seed)
    cameras = {}
    for k in range(count):
        R, _ = cv2.Rodrigues(rng.normal(size=3))
        cameras[f"cam{k:02d}"] = Camera(
            K=[[900 + k, 0, 320.5], [0, 905 + k, 240.25], [0, 0, 1]],
            R=R,
            t=rng.normal(size=3),
            dist=rng.normal(scale=0.01, size=5),
            width=640,
            height=480,
            role="rgb" if k % 2 == 0 else "ir",
        )
    return cameras


def assert_same_cameras(a, b, atol=1e-9):
    assert list(a) == list(b)
    for name in a:
        for key in ("K", "R", "t", "dist"):
            assert np.allclose(getattr(a[name], key), getattr(b[name], key), atol=atol), (name, key)
        assert (a[name].width, a[name].height, a[name].role) == (b[name].width, b[name].height, b[name].role)


def test_cameras_json_round_trip(tmp_path):
    cameras = random_cameras()
    write_cameras_json(tmp_path / "cameras.json", cameras)
    assert_same_cameras(read_cameras_json(tmp_path / "cameras.json"), cameras, atol=0)


def test_easymocap_round_trip_and_camera_centre(tmp_path):
    cameras = random_cameras()
    write_easymocap(tmp_path / "intri.yml", tmp_path / "extri.yml", cameras)
    loaded = read_easymocap(tmp_path / "intri.yml", tmp_path / "extri.yml")
    assert_same_cameras(loaded, cameras, atol=1e-9)
    for camera in loaded.values():
        assert np.allclose(camera.centre, -camera.R.T @ camera.t)
        # the centre projects to the camera origin: R c + t = 0
        assert np.allclose(camera.world_to_camera(camera.centre[None])[0], 0, atol=1e-12)


def test_easymocap_files_written_by_easymocap_need_sizes(tmp_path):
    """EasyMocap's own intri.yml has no image size and stores only the Rodrigues vector R_<cam>."""
    camera = random_cameras(1)["cam00"]
    intri = cv2.FileStorage(str(tmp_path / "intri.yml"), cv2.FILE_STORAGE_WRITE)
    intri.startWriteStruct("names", cv2.FILE_NODE_SEQ)
    intri.write("", "cam00")
    intri.endWriteStruct()
    intri.write("K_cam00", camera.K)
    intri.write("dist_cam00", camera.dist.reshape(1, 5))
    intri.release()
    extri = cv2.FileStorage(str(tmp_path / "extri.yml"), cv2.FILE_STORAGE_WRITE)
    extri.startWriteStruct("names", cv2.FILE_NODE_SEQ)
    extri.write("", "cam00")
    extri.endWriteStruct()
    extri.write("R_cam00", cv2.Rodrigues(camera.R)[0])
    extri.write("T_cam00", camera.t.reshape(3, 1))
    extri.release()
    with pytest.raises(CameraFileError, match="cam00.*no W_/H_"):
        read_easymocap(tmp_path / "intri.yml", tmp_path / "extri.yml")
    loaded = read_easymocap(tmp_path / "intri.yml", tmp_path / "extri.yml", sizes={"cam00": (640, 480)})["cam00"]
    assert np.allclose(loaded.R, camera.R, atol=1e-9) and (loaded.width, loaded.height) == (640, 480)


def test_camera_file_errors_name_file_and_camera(tmp_path):
    path = tmp_path / "cameras.json"
    path.write_text(json.dumps({"cam00": {"K": np.eye(3).tolist(), "R": np.eye(3).tolist()}}))
    with pytest.raises(CameraFileError, match=r"cameras.json: camera 'cam00' lacks dist, t, width, height, role"):
        read_cameras_json(path)
    cameras = random_cameras(1)
    cameras["cam00"].R = np.diag([1.0, 1.0, -1.0])
    write_cameras_json(path, cameras)
    with pytest.raises(CameraFileError, match="cam00.*not a rotation"):
        read_cameras_json(path)
    with pytest.raises(CameraFileError, match="file not found"):
        read_easymocap(tmp_path / "missing.yml", tmp_path / "extri.yml")


def test_projection_matches_pinhole_without_distortion():
    camera = Camera(K=[[800, 0, 320], [0, 800, 240], [0, 0, 1]], t=[0, 0, 2], width=640, height=480)
    pixels = camera.project(np.array([[0.1, -0.05, 0.0]]))
    assert np.allclose(pixels, [[320 + 800 * 0.05, 240 - 800 * 0.025]])


@pytest.mark.parametrize("suffix, bits, atol", [(".png", 8, 0.5 / 255), (".png", 16, 0.5 / 65535), (".jpg", 8, 0.08)])
def test_image_round_trip(tmp_path, suffix, bits, atol):
    rng = np.random.default_rng(0)
    image = cv2.GaussianBlur(rng.random((48, 64, 3)).astype(np.float32), (7, 7), 2)  # smooth: JPEG keeps it
    write_image(tmp_path / f"image{suffix}", image, bits=bits)
    loaded = read_image(tmp_path / f"image{suffix}")
    assert loaded.shape == (48, 64, 3) and loaded.dtype == np.float32
    assert np.abs(loaded - image).max() <= atol


def test_grey_image_and_exr_keep_float_values(tmp_path):
    depth = np.random.default_rng(1).random((30, 40)).astype(np.float32) * 3.0
    write_image(tmp_path / "depth.exr", depth)
    assert np.array_equal(read_image(tmp_path / "depth.exr")[:, :, 0], depth)
    write_image(tmp_path / "mask.png", depth[:, :, None] > 1.5)
    assert read_image(tmp_path / "mask.png").shape == (30, 40, 1)


def test_truncated_and_missing_images_are_reported(tmp_path):
    image = np.random.default_rng(2).random((40, 40, 3))
    for suffix in (".png", ".jpg"):
        path = tmp_path / f"image{suffix}"
        write_image(path, image)
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
        with pytest.raises(ImageFileError, match=f"image{suffix}: truncated"):
            read_image(path)
    with pytest.raises(ImageFileError, match="nothing.png: file not found"):
        read_image(tmp_path / "nothing.png")


def test_atomic_path_leaves_nothing_after_a_failure(tmp_path):
    target = tmp_path / "out" / "result.npz"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as temporary:
            np.savez(temporary, a=np.zeros(3))
            raise RuntimeError("interrupted")
    assert not target.exists() and list(target.parent.iterdir()) == []
    with atomic_path(target) as temporary:
        np.savez(temporary, a=np.zeros(3))
    assert np.load(target)["a"].shape == (3,) and len(list(target.parent.iterdir())) == 1


def cube_mesh():
    vertices = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    faces = np.array(
        [
            [0, 1, 3],
            [0, 3, 2],
            [4, 6, 7],
            [4, 7, 5],
            [0, 4, 5],
            [0, 5, 1],
            [2, 3, 7],
            [2, 7, 6],
            [0, 2, 6],
            [0, 6, 4],
            [1, 5, 7],
            [1, 7, 3],
        ]
    )
    return vertices, faces


def test_ply_round_trip_with_colours(tmp_path):
    vertices, faces = cube_mesh()
    colours = np.random.default_rng(3).random((8, 3))
    write_mesh(tmp_path / "cube.ply", Mesh(vertices, faces, vertex_colors=colours))
    loaded = read_mesh(tmp_path / "cube.ply")
    assert np.allclose(loaded.vertices, vertices) and np.array_equal(loaded.faces, faces)
    assert np.abs(loaded.vertex_colors - colours).max() <= 0.5 / 255 + 1e-9  # PLY stores 8-bit colours


def test_obj_round_trip_keeps_uv_wedges_and_texture(tmp_path):
    vertices, faces = cube_mesh()
    rng = np.random.default_rng(4)
    uvs = rng.random((36, 2))
    uv_faces = np.arange(36).reshape(12, 3)  # every corner its own wedge: seams everywhere
    texture = rng.random((16, 16, 3)).astype(np.float32)
    write_mesh(tmp_path / "cube.obj", Mesh(vertices, faces, uvs=uvs, uv_faces=uv_faces, texture=texture))
    assert (tmp_path / "cube.mtl").is_file() and (tmp_path / "cube.png").is_file()
    loaded = read_mesh(tmp_path / "cube.obj")
    assert np.allclose(loaded.vertices, vertices) and np.array_equal(loaded.faces, faces)
    assert np.allclose(loaded.uvs[loaded.uv_faces], uvs[uv_faces], atol=1e-6)
    assert np.abs(loaded.texture - texture).max() <= 0.5 / 255 + 1e-6


def test_the_numpy_obj_reader_agrees_with_the_line_parser_and_leaves_it_other_files(tmp_path, monkeypatch):
    from smplxlite.io import meshes

    vertices, faces = cube_mesh()
    uvs = np.random.default_rng(5).random((36, 2))
    write_mesh(tmp_path / "cube.obj", Mesh(vertices, faces, uvs=uvs, uv_faces=np.arange(36).reshape(12, 3)))
    fast = read_mesh(tmp_path / "cube.obj")
    monkeypatch.setattr(meshes, "_read_obj_triangles", lambda path, text: None)
    slow = read_mesh(tmp_path / "cube.obj")
    for name in ("vertices", "faces", "uvs", "uv_faces"):
        assert np.array_equal(getattr(fast, name), getattr(slow, name)), name
    monkeypatch.undo()
    path = tmp_path / "negative.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\n")  # relative ids: the line parser's
    assert meshes._read_obj_triangles(path, path.read_text()) is None
    assert np.array_equal(read_mesh(path).faces, [[0, 1, 2]])


def test_obj_polygons_are_triangulated_and_bad_lines_named(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n")
    assert np.array_equal(read_mesh(path).faces, [[0, 1, 2], [0, 2, 3]])
    path.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises(MeshFileError, match=r"quad.obj:3: malformed line"):
        read_mesh(path)


def test_project_many_matches_opencv_for_every_camera():
    from smplxlite.geometry import intrinsics, look_at, project_many

    K = intrinsics(640, 480, 70.0)
    cameras = [
        look_at([2.0, 1.5, 2.0], [0, 1, 0], K, 640, 480, dist=[-0.2, 0.05, 0.001, -0.002, 0.01]),
        look_at([-2.0, 1.0, 1.0], [0, 1, 0], K, 640, 480, dist=[0.1, -0.02, 0, 0, 0, 0.01, 0.002, 0.0]),
        look_at([0.0, 2.0, -2.5], [0, 1, 0], K, 640, 480),
    ]
    points = np.random.default_rng(3).uniform([-0.5, 0.3, -0.5], [0.5, 1.8, 0.5], (40, 3))
    pixels, depth = project_many(cameras, points)
    for index, camera in enumerate(cameras):
        np.testing.assert_allclose(pixels[index], camera.project(points), atol=1e-8)  # OpenCV's own model, to rounding
        np.testing.assert_allclose(depth[index], camera.world_to_camera(points)[:, 2], atol=1e-12)
