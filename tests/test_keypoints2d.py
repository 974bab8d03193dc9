"""2D keypoint backends with tiny networks built here (the real OpenPose and RTMW weights cannot be bundled), the
COCO-WholeBody mapping, heatmap and crop geometry, settings, and the per-chunk stage on a small capture layout.

The tiny networks are ONNX graphs (opset 18) whose outputs are constants (plus 0 x the input's mean, so that the
input is used): Gaussian heatmaps with known sub-cell centres for cv2.dnn (OpenPose's layout), SimCC logits with a
known argmax for onnxruntime (RTMW's layout). The decoded pixels are then known exactly up to float32 rounding.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import onnx
import pytest
import yaml
from onnx import TensorProto, helper, numpy_helper

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, NUM_KEYPOINTS, RIGHT_HAND
from smplxlite.io.images import write_image
from smplxlite.io.keypoints import KeypointsError, read_annots, write_annots, write_openpose
from smplxlite.keypoints2d import (
    AnnotsSettings,
    Keypoints2dSettings,
    OnnxWholeBodySettings,
    OpenPoseSettings,
    PrecomputedKeypoints,
    coco_wholebody_to_ours,
    crop_view,
    detect_chunk,
    detector_from_settings,
    face_box,
    from_crop,
    hand_box,
    heatmap_peaks,
)


def constant_network(path, input_shape, outputs: dict[str, np.ndarray]):
    """An ONNX model with input 'image' of `input_shape` whose outputs are the given constants."""
    nodes = [
        helper.make_node("ReduceMean", ["image"], ["mean"], keepdims=0),  # a scalar
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
    ]
    initialisers = [numpy_helper.from_array(np.zeros((), np.float32), "zero")]
    infos = []
    for name, value in outputs.items():
        initialisers.append(numpy_helper.from_array(value.astype(np.float32), f"{name}_constant"))
        nodes.append(helper.make_node("Add", [f"{name}_constant", "nothing"], [name]))
        infos.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(value.shape)))
    graph = helper.make_graph(
        nodes,
        "tiny",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, list(input_shape))],
        infos,
        initialisers,
    )
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 18)], ir_version=9), path)
    return str(path)


def gaussian_heatmaps(centres: np.ndarray, values: np.ndarray, shape, sigma: float = 1.2, extra: int = 1) -> np.ndarray:
    """(1, K + extra, h, w) heatmaps with a Gaussian of peak `values` (K,) at `centres` (K, 2) cells (column, row)."""
    height, width = shape
    rows, cols = np.mgrid[0:height, 0:width]
    maps = [
        value * np.exp(-((cols - x) ** 2 + (rows - y) ** 2) / (2 * sigma**2)) for (x, y), value in zip(centres, values)
    ]
    maps += [np.zeros(shape)] * extra  # background channel (and PAFs, which the decoder ignores)
    return np.stack(maps)[None]


def test_coco_wholebody_133_maps_to_our_118():
    wholebody = np.c_[np.arange(133.0), 1000.0 + np.arange(133), np.linspace(0.5, 1, 133)]
    wholebody[12, 2] = 0.0  # right hip missing: mid_hip is missing too
    ours = coco_wholebody_to_ours(wholebody)
    expected_body = {
        0: 0,
        2: 6,
        3: 8,
        4: 10,
        5: 5,
        6: 7,
        7: 9,
        10: 14,
        11: 16,
        12: 11,
        13: 13,
        14: 15,
        15: 2,
        16: 1,
        17: 4,
        18: 3,
        19: 17,
        20: 18,
        21: 19,
        22: 20,
        23: 21,
        24: 22,
    }
    for body25, index in expected_body.items():
        np.testing.assert_array_equal(ours[body25], wholebody[index])
    np.testing.assert_allclose(ours[1], [5.5, 1005.5, wholebody[5, 2]])  # neck: shoulders' midpoint, lower confidence
    assert not ours[8].any() and not ours[9].any()  # mid_hip and right hip
    np.testing.assert_array_equal(ours[LEFT_HAND], wholebody[91:112])
    np.testing.assert_array_equal(ours[RIGHT_HAND], wholebody[112:133])
    np.testing.assert_array_equal(ours[FACE], wholebody[40:91])  # face 68 less its 17 contour points (23..39)
    with pytest.raises(ValueError, match=r"shape \(133, 3\)"):
        coco_wholebody_to_ours(np.zeros((17, 3)))


def test_heatmap_peaks_recover_gaussian_centres():
    centres = np.array([[3.3, 4.7], [10.0, 2.0], [0.0, 11.0], [7.45, 6.55]])
    values = np.array([0.9, 0.5, 0.7, 0.3])
    peaks = heatmap_peaks(gaussian_heatmaps(centres, values, (12, 16), extra=0)[0])
    # the log-parabola is exact for a Gaussian (float64 here), in place and value; the border peak (third) sits on
    # its cell, which is not refined
    np.testing.assert_allclose(peaks, np.c_[centres, values], atol=1e-9)


@pytest.mark.parametrize("mirror", [False, True])
@pytest.mark.parametrize("size", [(60, 45), (300, 225)])  # an enlarging and a shrinking (area-resampled) crop
def test_crop_view_and_from_crop_agree_with_the_image(size, mirror):
    height, width = 240, 320
    rows, cols = np.mgrid[0:height, 0:width]
    dot = np.array([171.3, 118.6])
    image = np.exp(-((cols - dot[0]) ** 2 + (rows - dot[1]) ** 2) / (2 * 4.0**2))[..., None].repeat(3, axis=2)
    crop, scale = crop_view(image, (165.0, 121.0), size, (64, 48), mirror)
    assert crop.shape == (48, 64, 3) and scale == pytest.approx(max(size[0] / 64, size[1] / 48))
    weights = crop[..., 0] / crop[..., 0].sum()
    rows, cols = np.mgrid[0:48, 0:64]
    centroid = np.array([[(weights * cols).sum(), (weights * rows).sum()]])
    # the blob lies well inside both crops; its centroid moves by resampling only (under 0.05 input pixels)
    np.testing.assert_allclose(from_crop(centroid, (165.0, 121.0), scale, (64, 48), mirror)[0], dot, atol=0.05 * scale)


BODY_PIXELS = (
    np.array(
        [  # a person standing in a 256 x 192 image, body25 order
            [128, 40],
            [128, 60],
            [112, 62],
            [104, 84],
            [100, 104],
            [144, 62],
            [152, 84],
            [156, 104],
            [128, 110],
            [118, 110],
            [117, 140],
            [116, 170],
            [138, 110],
            [139, 140],
            [140, 170],
            [124, 36],
            [132, 36],
            [119, 38],
            [137, 38],
            [146, 178],
            [150, 176],
            [138, 174],
            [110, 178],
            [106, 176],
            [118, 174],
        ],
        dtype=float,
    )
    * [1.0, 0.85]
    + 0.3
)  # inside the body heatmap's interior cells (a border peak is not refined)


def openpose_models(tmp_path, weak_part: int | None = None):
    """Body (input 128 x 96, stride 8), hand and face (64 x 64, stride 8) networks, and the expected keypoints
    for a 256 x 192 image (body scale 2)."""
    body_cells = ((BODY_PIXELS - [128, 96]) / 2 + [64, 48] + 0.5) / 8 - 0.5  # inverse of the decoding
    values = np.full(25, 0.9)
    if weak_part is not None:
        values[weak_part] = 0.01
    body = constant_network(
        tmp_path / "body.onnx", (1, 3, 96, 128), {"heatmaps": gaussian_heatmaps(body_cells, values, (12, 16), extra=53)}
    )
    rng = np.random.default_rng(0)
    hand_cells = rng.uniform(1.5, 6.5, (21, 2))
    face_cells = rng.uniform(1.5, 6.5, (70, 2))
    hand = constant_network(
        tmp_path / "hand.onnx", (1, 3, 64, 64), {"heatmaps": gaussian_heatmaps(hand_cells, np.full(21, 0.8), (8, 8))}
    )
    face = constant_network(
        tmp_path / "face.onnx", (1, 3, 64, 64), {"heatmaps": gaussian_heatmaps(face_cells, np.full(70, 0.8), (8, 8))}
    )
    return body, hand, face, hand_cells, face_cells


def expected_in_box(cells, centre, side, mirror=False):
    u = (cells + 0.5) * 8 - 0.5
    if mirror:
        u[:, 0] = 63 - u[:, 0]
    return (u - 32) * side / 64 + centre


def test_openpose_backend_decodes_body_hands_and_face(tmp_path):
    body, hand, face, hand_cells, face_cells = openpose_models(tmp_path, weak_part=20)
    settings = Keypoints2dSettings(
        backend="openpose",
        openpose=OpenPoseSettings(
            body_model=body,
            hand_model=hand,
            face_model=face,
            body_input_size=(128, 96),
            hand_input_size=(64, 64),
            face_input_size=(64, 64),
        ),
    )
    keypoints = detector_from_settings(settings).detect(np.zeros((192, 256, 3), np.float32))
    # float32 heatmaps: the log-parabola refinement is exact to about 1e-4 cells, i.e. well under 0.01 pixels
    found = np.arange(25) != 20
    np.testing.assert_allclose(keypoints[BODY][found, :2], BODY_PIXELS[found], atol=0.01)
    np.testing.assert_allclose(keypoints[BODY][found, 2], 0.9, atol=1e-6)
    assert not keypoints[20].any()  # left small toe: peak 0.01 under body_threshold 0.05
    # hand boxes by OpenPose's rule: 0.33 forearm beyond the wrist, 1.5 x max(forearm, 0.9 upper arm) wide
    for part, (wrist, elbow, shoulder), mirror in ((LEFT_HAND, (7, 6, 5), True), (RIGHT_HAND, (4, 3, 2), False)):
        w, e, s = BODY_PIXELS[[wrist, elbow, shoulder]]
        side = 1.5 * max(np.linalg.norm(w - e), 0.9 * np.linalg.norm(e - s))
        np.testing.assert_allclose(
            keypoints[part][:, :2], expected_in_box(hand_cells, w + 0.33 * (w - e), side, mirror), atol=0.01
        )
    p = BODY_PIXELS
    estimates = [
        ((p[1] + p[0]) / 2, 2 * np.linalg.norm(p[1] - p[0])),
        ((p[16] + p[15]) / 2, 3 * np.linalg.norm(p[16] - p[15])),
        ((p[18] + p[17]) / 2, 2 * np.linalg.norm(p[18] - p[17])),
    ]
    centre, side = np.mean([c for c, _ in estimates], axis=0), np.mean([s for _, s in estimates])
    np.testing.assert_allclose(keypoints[FACE][:, :2], expected_in_box(face_cells, centre, side)[17:68], atol=0.01)


def test_openpose_without_hand_or_face_models_leaves_them_missing(tmp_path):
    body, *_ = openpose_models(tmp_path)
    detector = detector_from_settings(
        Keypoints2dSettings(backend="openpose", openpose=OpenPoseSettings(body_model=body, body_input_size=(128, 96)))
    )
    keypoints = detector.detect(np.zeros((192, 256, 3), np.float32))
    np.testing.assert_allclose(keypoints[BODY][:, :2], BODY_PIXELS, atol=0.01)
    assert not keypoints[25:].any()


def test_openpose_boxes_need_confident_keypoints():
    body = np.c_[BODY_PIXELS, np.full(25, 0.9)]
    settings = OpenPoseSettings()
    assert hand_box(body, "left", settings) is not None
    body[6, 2] = 0.2  # left elbow under box_threshold 0.25
    assert hand_box(body, "left", settings) is None and hand_box(body, "right", settings) is not None
    body[[0, 15, 16, 17, 18], 2] = 0.0
    assert face_box(body, settings) is None


def wholebody_model(tmp_path, bins_x, bins_y, scores):
    """SimCC model: input (1, 3, 64, 48) (h x w), split ratio 2, so 96 x bins and 128 y bins."""
    simcc_x = np.full((1, 133, 96), -1.0)
    simcc_y = np.full((1, 133, 128), -1.0)
    simcc_x[0, np.arange(133), bins_x] = scores
    simcc_y[0, np.arange(133), bins_y] = scores + 0.05
    return constant_network(tmp_path / "rtmw.onnx", (1, 3, 64, 48), {"simcc_x": simcc_x, "simcc_y": simcc_y})


def test_onnx_backend_decodes_simcc_in_a_configured_box(tmp_path):
    rng = np.random.default_rng(1)
    bins_x, bins_y = rng.integers(0, 96, 133), rng.integers(0, 128, 133)
    scores = rng.uniform(0.4, 1.0, 133)
    scores[[0, 100]] = 0.2  # under the threshold 0.3: nose and a left-hand point missing
    model = wholebody_model(tmp_path, bins_x, bins_y, scores)
    settings = Keypoints2dSettings(backend="onnx", onnx=OnnxWholeBodySettings(model=model, box=(40, 30, 140, 230)))
    detector = detector_from_settings(settings)
    assert detector.input_size == (48, 64)  # from the model's input shape
    wholebody = detector.detect_wholebody(np.zeros((240, 320, 3), np.float32))
    # box centre (90, 130), padded size 125 x 250, at the input's aspect 48:64: 250 / 64 image pixels per input pixel
    scale = 250 / 64
    expected = np.c_[(bins_x / 2 - 24) * scale + 90, (bins_y / 2 - 32) * scale + 130, scores]
    expected[[0, 100]] = 0.0
    np.testing.assert_allclose(wholebody, expected, atol=1e-4)
    np.testing.assert_allclose(
        detector.detect(np.zeros((240, 320, 3), np.float32)), coco_wholebody_to_ours(expected), atol=1e-4
    )


def test_onnx_backend_uses_the_whole_image_without_a_box(tmp_path):
    bins_x, bins_y = np.full(133, 48), np.full(133, 64)  # the input's centre
    model = wholebody_model(tmp_path, bins_x, bins_y, np.full(133, 0.9))
    wholebody = detector_from_settings(
        Keypoints2dSettings(backend="onnx", onnx=OnnxWholeBodySettings(model=model))
    ).detect_wholebody(np.zeros((240, 320, 3), np.float32))
    np.testing.assert_allclose(wholebody[:, :2], np.tile([160.0, 120.0], (133, 1)), atol=1e-4)


def test_settings_from_config_and_their_errors(tmp_path):
    settings = Keypoints2dSettings.from_config(
        {
            "backend": "onnx",
            "annots": {"source": "openpose", "person": 2},
            "openpose": {"body_input_size": [320, 240]},
            "onnx": {"model": "m.onnx", "box": [0, 0, 10, 20], "input_size": None},
        }
    )
    assert settings.openpose.body_input_size == (320, 240) and settings.onnx.box == (0, 0, 10, 20)
    assert settings.annots == AnnotsSettings(source="openpose", person=2)
    with pytest.raises(ValueError, match="keypoints2d.backend is 'mediapipe'"):
        Keypoints2dSettings(backend="mediapipe")
    with pytest.raises(ValueError, match="keypoints2d.annots.source is 'coco'"):
        Keypoints2dSettings(annots=AnnotsSettings(source="coco"))
    with pytest.raises(ValueError, match="has no image detector"):
        detector_from_settings(Keypoints2dSettings())
    with pytest.raises(ValueError, match="keypoints2d.openpose.body_model is not set"):
        detector_from_settings(Keypoints2dSettings(backend="openpose"))
    with pytest.raises(ValueError, match="missing.onnx: OpenPose network file not found"):
        detector_from_settings(
            Keypoints2dSettings(
                backend="openpose", openpose=OpenPoseSettings(body_model=str(tmp_path / "missing.onnx"))
            )
        )
    with pytest.raises(ValueError, match="m.onnx: keypoints2d.onnx.model not found"):
        detector_from_settings(settings)


RIG = {
    "cameras": [
        {"name": "rgb_00", "role": "rgb", "width": 256, "height": 192},
        {"name": "rgb_01", "role": "rgb", "width": 256, "height": 192},
        {"name": "ir_00", "role": "ir", "width": 32, "height": 24},
    ],
    "stereo_pairs": [],
    "board": {
        "squares_x": 5,
        "squares_y": 7,
        "square_length": 0.04,
        "marker_length": 0.03,
        "dictionary": "DICT_5X5_100",
    },
}


def make_capture(root, frames=(0, 1), annots=True):
    """rig.yaml, black RGB views, EasyMocap annots for rgb_00 and OpenPose files for rgb_01."""
    root.mkdir(parents=True)
    (root / "rig.yaml").write_text(yaml.safe_dump(RIG))
    truth = {}
    for k, camera in enumerate(("rgb_00", "rgb_01")):
        for frame in frames:
            write_image(root / "rgb" / camera / f"{frame:06d}.png", np.zeros((192, 256, 3)))
            keypoints = np.c_[
                BODY_PIXELS.repeat(5, axis=0)[:NUM_KEYPOINTS] + 10 * frame + k, np.full(NUM_KEYPOINTS, 0.7)
            ]
            truth[camera, frame] = keypoints
            if not annots:
                continue
            if camera == "rgb_00":
                write_annots(root / "annots" / camera / f"{frame:06d}.json", keypoints, 256, 192, "x.png")
            else:
                write_openpose(root / "openpose" / camera / f"{frame:06d}_keypoints.json", keypoints)
    return root, truth


def test_detect_chunk_copies_precomputed_keypoints_of_both_layouts(tmp_path, caplog):
    root, truth = make_capture(tmp_path / "capture")
    assert [PrecomputedKeypoints(root).layout(camera) for camera in ("rgb_00", "rgb_01")] == ["easymocap", "openpose"]
    with caplog.at_level(logging.INFO):
        found = detect_chunk(root, None, [0, 1], Keypoints2dSettings(), tmp_path / "out" / "000000")
    assert found == {"rgb_00": {0: 118, 1: 118}, "rgb_01": {0: 118, 1: 118}}
    for (camera, frame), keypoints in truth.items():
        path = tmp_path / "out" / "000000" / camera / f"{frame:06d}.json"
        np.testing.assert_allclose(read_annots(path), keypoints, atol=5e-4)
        data = json.loads(path.read_text())
        assert (data["width"], data["height"], data["filename"]) == (256, 192, f"rgb/{camera}/{frame:06d}.png")
    assert "keypoints: views: 4 of 4" in caplog.text
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["000000"]  # the staging folder is gone


def test_detect_chunk_stops_before_writing_on_missing_or_bad_files(tmp_path):
    root, _ = make_capture(tmp_path / "capture")
    out = tmp_path / "out" / "000000"
    (root / "annots" / "rgb_00" / "000001.json").unlink()
    with pytest.raises(
        KeypointsError, match=r"camera 'rgb_00': 1 of 2 keypoint files missing: .*annots/rgb_00/000001.json"
    ):
        detect_chunk(root, None, [0, 1], Keypoints2dSettings(), out)
    with pytest.raises(
        KeypointsError, match=r"camera 'rgb_01': no precomputed keypoints: folder .*annots/rgb_01 not found"
    ):
        detect_chunk(root, ["rgb_01"], [0], Keypoints2dSettings(annots=AnnotsSettings(source="easymocap")), out)
    with pytest.raises(KeypointsError, match="ir_00 not RGB cameras of the rig"):
        detect_chunk(root, ["ir_00"], [0], Keypoints2dSettings(), out)
    data = json.loads((root / "annots" / "rgb_00" / "000000.json").read_text())
    data["annots"][0]["handl2d"] = data["annots"][0]["handl2d"][:20]
    (root / "annots" / "rgb_00" / "000000.json").write_text(json.dumps(data))
    with pytest.raises(KeypointsError, match="annots/rgb_00/000000.json: 'handl2d' has 20 keypoints, expected 21"):
        detect_chunk(root, ["rgb_00"], [0], Keypoints2dSettings(), out)
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


def test_detect_chunk_reports_an_empty_view(tmp_path, caplog):
    root, _ = make_capture(tmp_path / "capture", frames=(0,))
    (root / "openpose" / "rgb_01" / "000000_keypoints.json").write_text('{"version": 1.3, "people": []}')
    found = detect_chunk(root, None, [0], Keypoints2dSettings(), tmp_path / "out")
    assert found == {"rgb_00": {0: 118}, "rgb_01": {0: 0}}
    assert "camera 'rgb_01' frame 0:" in caplog.text and "no person in the file" in caplog.text
    assert not read_annots(tmp_path / "out" / "rgb_01" / "000000.json").any()


def test_detect_chunk_runs_a_model_backend_on_the_images(tmp_path):
    root, _ = make_capture(tmp_path / "capture", annots=False)
    body, *_ = openpose_models(tmp_path)
    settings = Keypoints2dSettings(
        backend="openpose", openpose=OpenPoseSettings(body_model=body, body_input_size=(128, 96))
    )
    detect_chunk(root, ["rgb_01"], [0, 1], settings, tmp_path / "out")
    for frame in (0, 1):
        np.testing.assert_allclose(
            read_annots(tmp_path / "out" / "rgb_01" / f"{frame:06d}.json")[BODY, :2], BODY_PIXELS, atol=0.01
        )
    (root / "rgb" / "rgb_00" / "000001.png").unlink()
    with pytest.raises(KeypointsError, match=r"1 RGB image\(s\) missing: .*rgb/rgb_00/000001.png"):
        detect_chunk(root, None, [0, 1], settings, tmp_path / "out2")
    assert not (tmp_path / "out2").exists()
