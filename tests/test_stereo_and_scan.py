"""IR stereo depth and scans on the tiny capture against its ground truth; pairs that cannot be rectified; the
ONNX matcher hook; an empty frame.

Thresholds on the tiny rig (IR 400 x 300, focal 376 px, 25 cm baseline, subject 2.4 m away): a disparity error of
0.12 px, what SGBM's sub-pixel interpolation gives on dot patterns, is 7 mm of depth there (7.4 mm measured), so the
test holds the median depth error at 10 mm and valid depth on 90 % of the foreground (98 % measured); the scan's
chamfer distance to the part of the clothed ground truth that the IR cameras see at 20 mm, as one component. The
demo rig (800 x 600, 30 cm) reaches the 3 mm goals; docs/benchmarks.md has its figures.
"""

from __future__ import annotations

import numpy as np
import pytest

from smplxlite.geometry import Camera, RectificationError, camera_rays, rectify_pair
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.capture import read_capture
from smplxlite.io.images import read_image
from smplxlite.io.meshes import read_mesh
from smplxlite.mesh import holes
from smplxlite.metrics import chamfer, sample_surface
from smplxlite.render import RayScene
from smplxlite.scan import ScanSettings, fuse, reconstruct
from smplxlite.scoring import seen_from
from smplxlite.stereo import StereoError, StereoSettings, disparity_search, pair_depth

pytestmark = pytest.mark.slow
FRAME = 1


@pytest.fixture(scope="module")
def capture(anny_model_file, tmp_path_factory):
    from smplxlite.synthetic import SyntheticSettings, generate_capture

    root = tmp_path_factory.mktemp("stereo") / "s01" / "posing"
    generate_capture(
        SyntheticSettings.from_config({"preset": "tiny"}, seed=3), anny_model_file, "s01", "posing", [FRAME], root
    )
    return root


@pytest.fixture(scope="module")
def depths(capture):
    loaded = read_capture(capture)
    cameras = read_cameras_json(capture / "gt" / "cameras.json")
    truth = read_mesh(capture / "gt" / "meshes" / f"{FRAME:06d}.ply")
    scene = RayScene()
    scene.add(truth.vertices, truth.faces)
    views = []
    for left, right in loaded.rig.stereo_pairs:
        rectification = rectify_pair(cameras[left], cameras[right], f"{left}-{right}")
        mask = read_image(capture / "gt" / "masks" / left / f"{FRAME:06d}.png")[..., 0] > 0.5
        depth, confidence = pair_depth(
            read_image(loaded.view_path("ir", left, FRAME)),
            read_image(loaded.view_path("ir", right, FRAME)),
            mask,
            rectification,
            StereoSettings(),
        )
        origins, directions = camera_rays(rectification.camera)
        hits = scene.cast(origins, directions)
        true_depth = np.where(hits.hit, hits.distance * (directions @ rectification.camera.R[2]), 0.0).reshape(
            depth.shape
        )
        views.append((depth, confidence, true_depth, rectification.camera))
    return views, truth, cameras, scene


def test_depth_matches_the_ground_truth_on_the_foreground(depths):
    views, *_ = depths
    for depth, confidence, truth, _ in views:
        foreground = truth > 0
        valid = (depth > 0) & foreground
        assert valid.sum() >= 0.9 * foreground.sum()
        assert np.median(np.abs(depth[valid] - truth[valid])) < 0.010
        assert np.all(confidence[depth > 0] >= StereoSettings().min_confidence)


def test_the_wls_filter_is_the_alternative(depths, capture):
    views, *_ = depths
    loaded = read_capture(capture)
    cameras = read_cameras_json(capture / "gt" / "cameras.json")
    for (left, right), (depth, _, truth, _) in zip(loaded.rig.stereo_pairs, views):
        mask = read_image(capture / "gt" / "masks" / left / f"{FRAME:06d}.png")[..., 0] > 0.5
        filtered, _ = pair_depth(
            read_image(loaded.view_path("ir", left, FRAME)),
            read_image(loaded.view_path("ir", right, FRAME)),
            mask,
            rectify_pair(cameras[left], cameras[right]),
            StereoSettings(filter="wls"),
        )
        kept = (filtered > 0) & (truth > 0)
        assert np.median(np.abs(filtered[kept] - truth[kept])) < 0.015
        # the left-right confidence keeps the silhouette's rim, which the WLS confidence drops
        assert ((depth > 0) & (truth > 0)).sum() > kept.sum()
    with pytest.raises(StereoError, match="must be 'lr' or 'wls'"):
        StereoSettings(filter="median")


def test_scan_is_one_surface_near_the_ground_truth(depths):
    views, truth, cameras, scene = depths
    cloud = fuse([(depth, camera) for depth, _, _, camera in views], ScanSettings())
    reconstruction = reconstruct(cloud, ScanSettings())
    mesh = reconstruction.mesh
    import open3d as o3d

    # the largest-component step reports what it dropped: floaters, not a part of the person
    assert reconstruction.dropped_area < 0.01 * (
        0.5
        * np.linalg.norm(
            np.cross(*(mesh.vertices[mesh.faces[:, k]] - mesh.vertices[mesh.faces[:, 0]] for k in (1, 2))), axis=1
        ).sum()
    )

    check = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces))
    assert len(np.asarray(check.cluster_connected_triangles()[1])) == 1
    points = sample_surface(truth, 50_000, np.random.default_rng(0))
    seen = np.zeros(len(points), dtype=bool)
    for camera in cameras.values():
        if camera.role == "ir":
            seen |= seen_from(scene, camera.centre, points, tolerance=0.003)
    result = chamfer(mesh, truth, samples=50_000, truth_points=points[seen])
    assert result["chamfer_mm"] < 20


def test_holes_are_measured_by_their_radius():

    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))])
    assert len(holes(corners, faces)) == 0
    open_box = holes(corners, faces[2:])  # one side of the unit cube missing
    assert len(open_box) == 1 and open_box[0] == pytest.approx(np.sqrt(0.5))


def test_pairs_that_cannot_be_rectified_are_named():
    K = np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]])
    left = Camera(K=K, width=320, height=240, role="ir")
    with pytest.raises(RectificationError, match="pair a-b: the cameras are 0.00 mm apart"):
        rectify_pair(left, Camera(K=K, width=320, height=240, role="ir"), "a-b")
    with pytest.raises(RectificationError, match="baseline does not run along"):
        rectify_pair(left, Camera(K=K, t=[0, -0.12, 0], width=320, height=240, role="ir"), "a-b")
    with pytest.raises(RectificationError, match="image sizes differ"):
        rectify_pair(left, Camera(K=K, t=[-0.12, 0, 0], width=640, height=480, role="ir"), "a-b")


def test_the_disparity_search_covers_the_configured_depth_range():
    # focal x baseline 94 px m (the tiny rig): 1 m is 94 px of disparity and 5 m 18.8 px
    low, count = disparity_search(94.0, StereoSettings(depth_range=(1.0, 5.0)))
    assert low == 18 and low + count >= 94 and count % 16 == 0 and count < 94
    assert disparity_search(94.0, StereoSettings(depth_range=(1.0, 5.0), num_disparities=32)) == (18, 32)
    with pytest.raises(StereoError, match="more than 512: raise near"):
        disparity_search(94.0, StereoSettings(depth_range=(0.1, 5.0)))
    with pytest.raises(StereoError, match="0 < near < far"):
        disparity_search(94.0, StereoSettings(depth_range=(3.0, 2.0)))


def test_a_learned_matcher_given_as_onnx_replaces_sgbm(tmp_path):
    import onnx
    from onnx import TensorProto, helper

    # a stand-in matcher: disparity = 20 everywhere (left * 0 + 20), enough to check the plumbing and the units
    nodes = [
        helper.make_node("Mul", ["left", "zero"], ["nothing"]),
        helper.make_node("Add", ["nothing", "twenty"], ["disparity"]),
    ]
    constants = [
        helper.make_tensor("zero", TensorProto.FLOAT, [], [0.0]),
        helper.make_tensor("twenty", TensorProto.FLOAT, [], [20.0]),
    ]
    inputs = [helper.make_tensor_value_info(name, TensorProto.FLOAT, [1, 1, None, None]) for name in ("left", "right")]
    graph = helper.make_graph(
        nodes,
        "matcher",
        inputs,
        [helper.make_tensor_value_info("disparity", TensorProto.FLOAT, [1, 1, None, None])],
        constants,
    )
    path = tmp_path / "matcher.onnx"
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], ir_version=9), path)
    K = np.array([[300.0, 0, 159.5], [0, 300, 119.5], [0, 0, 1]])
    rectification = rectify_pair(
        Camera(K=K, width=320, height=240, role="ir"), Camera(K=K, t=[-0.1, 0, 0], width=320, height=240, role="ir")
    )
    image = np.random.default_rng(0).random((240, 320)).astype(np.float32)
    depth, _ = pair_depth(image, image, None, rectification, StereoSettings(model=str(path)))
    focal = rectification.camera.K[0, 0]
    assert np.median(depth[depth > 0]) == pytest.approx(focal * 0.1 / 20, rel=1e-4)


def test_an_empty_frame_gives_no_scan_and_says_so(caplog, tmp_path):
    from smplxlite.io.depth import write_depth, write_rectified_cameras
    from smplxlite.scan import scan_chunk

    K = np.array([[300.0, 0, 159.5], [0, 300, 119.5], [0, 0, 1]])
    write_rectified_cameras(tmp_path / "depth", {"ir00a": Camera(K=K, width=320, height=240, role="ir")})
    write_depth(tmp_path / "depth", "ir00a", 0, np.zeros((240, 320)), np.zeros((240, 320)))
    scan_chunk(tmp_path / "depth", [0], ScanSettings(), tmp_path / "scans")
    assert not (tmp_path / "scans" / "000000.ply").exists()
    assert "frame 0: only 0 points fused" in caplog.text
    assert "empty" in (tmp_path / "scans" / "summary.tsv").read_text()
