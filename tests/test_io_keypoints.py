"""Keypoint files: round trips of every format, the synthetic capture's annots and ground truth, and bad input.

Coordinates are written with 3 decimals (2D) and 6 (3D), so round trips hold to half a unit of the last decimal.
"""

from __future__ import annotations

import json
import logging

import numpy as np
import pytest

from smplxlite.body.keypoints import BODY, FACE, LEFT_HAND, NUM_KEYPOINTS, RIGHT_HAND
from smplxlite.io.keypoints import (
    KeypointsError,
    NoPersonError,
    SmplParameters,
    annots_json,
    openpose_json,
    read_annots,
    read_keypoints3d,
    read_openpose,
    read_smpl,
    write_annots,
    write_keypoints3d,
    write_openpose,
    write_smpl,
)


def random_keypoints(seed: int = 0, width: int = 640, height: int = 480) -> np.ndarray:
    """(118, 3) keypoints with about a fifth missing (confidence 0, x = y = 0)."""
    rng = np.random.default_rng(seed)
    keypoints = np.c_[
        rng.uniform(0, width, NUM_KEYPOINTS), rng.uniform(0, height, NUM_KEYPOINTS), rng.uniform(0.05, 1, NUM_KEYPOINTS)
    ]
    keypoints[rng.random(NUM_KEYPOINTS) < 0.2] = 0.0
    return keypoints


def test_annots_round_trip_keeps_our_order_and_writes_openpose_face70(tmp_path):
    keypoints = random_keypoints()
    path = tmp_path / "annots" / "cam03" / "000004.json"
    write_annots(path, keypoints, 640, 480, "rgb/cam03/000004.png")
    np.testing.assert_allclose(read_annots(path), keypoints, atol=5e-4)
    person = json.loads(path.read_text())["annots"][0]
    assert [len(person[key]) for key in ("keypoints", "handl2d", "handr2d", "face2d")] == [25, 21, 21, 70]
    face70 = np.array(person["face2d"])
    assert not face70[:17].any() and not face70[68:].any()
    np.testing.assert_allclose(face70[17:68], keypoints[FACE], atol=5e-4)
    assert list(tmp_path.rglob(".*")) == []  # no temporary file left beside the output


def test_openpose_round_trip_and_flat_layout(tmp_path):
    keypoints = random_keypoints(1)
    path = tmp_path / "000000_keypoints.json"
    write_openpose(path, keypoints)
    np.testing.assert_allclose(read_openpose(path), keypoints, atol=5e-4)
    person = json.loads(path.read_text())["people"][0]
    assert [
        len(person[key])
        for key in ("pose_keypoints_2d", "hand_left_keypoints_2d", "hand_right_keypoints_2d", "face_keypoints_2d")
    ] == [75, 63, 63, 210]
    np.testing.assert_allclose(np.reshape(person["hand_right_keypoints_2d"], (21, 3)), keypoints[RIGHT_HAND], atol=5e-4)


def test_keypoints3d_and_smpl_round_trips(tmp_path):
    rng = np.random.default_rng(2)
    points = np.c_[rng.normal(size=(NUM_KEYPOINTS, 3)), rng.uniform(0.1, 1, NUM_KEYPOINTS)]
    points[5] = 0.0
    write_keypoints3d(tmp_path / "keypoints3d" / "000007.json", points)
    np.testing.assert_allclose(read_keypoints3d(tmp_path / "keypoints3d" / "000007.json"), points, atol=5e-7)
    parameters = SmplParameters(
        Rh=rng.normal(size=3),
        Th=rng.normal(size=3),
        poses=rng.normal(size=63),
        shapes=rng.normal(size=10),
        expression=rng.normal(size=5),
        model="anny",
    )
    write_smpl(tmp_path / "smpl" / "000007.json", parameters)
    read = read_smpl(tmp_path / "smpl" / "000007.json")
    for key in ("Rh", "Th", "poses", "shapes", "expression"):
        np.testing.assert_allclose(getattr(read, key), getattr(parameters, key), atol=5e-9)
    assert read.model == "anny"  # the file says which model its poses follow
    entry = json.loads((tmp_path / "smpl" / "000007.json").read_text())[0]
    assert entry["id"] == 0 and len(entry["Rh"]) == 1 and len(entry["Rh"][0]) == 3  # EasyMocap's [[...]] nesting


def test_the_generators_ground_truth_layout_is_read(tmp_path):
    """gt/keypoints3d and gt/body as smplxlite.synthetic.generate writes them (its JSON, with its extra keys)."""
    rng = np.random.default_rng(3)
    keypoints = rng.normal(size=(NUM_KEYPOINTS, 3))
    (tmp_path / "keypoints3d.json").write_text(
        json.dumps([{"id": 0, "keypoints3d": np.c_[keypoints, np.ones(len(keypoints))].round(6).tolist()}]) + "\n"
    )
    pose = rng.normal(size=(24, 3))
    poses = pose.copy()
    poses[0] = 0.0
    (tmp_path / "body.json").write_text(
        json.dumps(
            [
                {
                    "id": 0,
                    "Rh": [pose[0].round(8).tolist()],
                    "Th": [[0.1, 0.9, -0.2]],
                    "poses": [poses.reshape(-1).round(8).tolist()],
                    "shapes": [rng.normal(size=16).round(8).tolist()],
                    "expression": [rng.normal(size=8).round(6).tolist()],
                    "pose": pose.round(8).tolist(),
                    "translation": [0.1, 0.9, -0.2],
                }
            ]
        )
        + "\n"
    )
    points = read_keypoints3d(tmp_path / "keypoints3d.json")
    np.testing.assert_allclose(points, np.c_[keypoints, np.ones(NUM_KEYPOINTS)], atol=5e-7)
    body = read_smpl(tmp_path / "body.json")
    assert body.poses.shape == (72,) and body.shapes.shape == (16,) and body.expression.shape == (8,)
    np.testing.assert_allclose(body.Rh, pose[0], atol=5e-9)


@pytest.mark.slow
def test_the_synthetic_capture_reads_back(anny_model_file, tmp_path):
    """One frame of the tiny synthetic capture: every RGB view's annots, the 3D keypoints and body parameters."""
    from smplxlite.io.cameras import read_cameras_json
    from smplxlite.synthetic import SyntheticSettings, generate_capture

    root = tmp_path / "s01" / "walking"
    generate_capture(
        SyntheticSettings.from_config({"preset": "tiny"}, seed=4), anny_model_file, "s01", "walking", [0], root
    )
    cameras = read_cameras_json(root / "gt" / "cameras.json")
    points = read_keypoints3d(root / "gt" / "keypoints3d" / "000000.json")
    assert points.shape == (NUM_KEYPOINTS, 4) and np.all(points[:, 3] == 1)
    points = read_keypoints3d(root / "gt" / "detector_keypoints3d" / "000000.json")  # what the detector aims at
    body = read_smpl(root / "gt" / "body" / "000000.json")
    assert body.Rh.shape == (3,) and body.Th.shape == (3,) and len(body.poses) % 3 == 0 and len(body.shapes) > 0
    errors = []
    for name, camera in cameras.items():
        if camera.role == "rgb":
            annots = read_annots(root / "annots" / name / "000000.json")
            found = annots[:, 2] > 0.5
            errors.append(np.linalg.norm(annots[found, :2] - camera.project(points[found, :3]), axis=1))
    # the simulated detector's noise is 1.5 px; outliers and swaps are rare, so the median stays near it
    assert np.median(np.concatenate(errors)) < 3.0


def test_the_simulated_detector_writes_through_these_writers(tmp_path):
    from smplxlite.geometry import Camera
    from smplxlite.synthetic.detector import Detections
    from smplxlite.synthetic.detector import write_annots as write_detections

    keypoints = random_keypoints(4, 320, 240)
    camera = Camera(K=np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]]), width=320, height=240)
    detections = Detections(keypoints, np.ones(NUM_KEYPOINTS, bool), np.zeros(NUM_KEYPOINTS, bool), False)
    write_detections(tmp_path / "a.json", detections, camera, "rgb/c/000000.png")
    write_annots(tmp_path / "b.json", keypoints, 320, 240, "rgb/c/000000.png")
    assert (tmp_path / "a.json").read_text() == (tmp_path / "b.json").read_text()


def test_several_people_take_the_most_confident_or_the_one_asked_for(tmp_path):
    weak, strong = random_keypoints(5), random_keypoints(6)
    weak[:, 2] *= 0.1
    data = openpose_json(weak)
    data["people"] += openpose_json(strong)["people"]
    (tmp_path / "two_keypoints.json").write_text(json.dumps(data))
    np.testing.assert_allclose(read_openpose(tmp_path / "two_keypoints.json"), strong, atol=5e-4)
    np.testing.assert_allclose(read_openpose(tmp_path / "two_keypoints.json", person=0), weak, atol=5e-4)
    annots = annots_json(weak, 640, 480, "x.png", person_id=3)
    annots["annots"] += annots_json(strong, 640, 480, "x.png", person_id=7)["annots"]
    (tmp_path / "two.json").write_text(json.dumps(annots))
    np.testing.assert_allclose(read_annots(tmp_path / "two.json"), strong, atol=5e-4)
    np.testing.assert_allclose(read_annots(tmp_path / "two.json", person=3), weak, atol=5e-4)
    with pytest.raises(KeypointsError, match=r"two.json: no person with personID 5 \(present: \[3, 7\]\)"):
        read_annots(tmp_path / "two.json", person=5)


def test_absent_or_empty_hand_and_face_parts_are_missing(tmp_path):
    keypoints = random_keypoints(7)
    data = annots_json(keypoints, 640, 480, "x.png")
    del data["annots"][0]["handl2d"]
    data["annots"][0]["face2d"] = []
    (tmp_path / "body_only.json").write_text(json.dumps(data))
    read = read_annots(tmp_path / "body_only.json")
    assert not read[LEFT_HAND].any() and not read[FACE].any()
    np.testing.assert_allclose(read[BODY], keypoints[BODY], atol=5e-4)


def test_nan_and_infinite_values_become_missing_with_a_warning(tmp_path, caplog):
    keypoints = random_keypoints(8)
    keypoints[[0, 30, 70], 2] = 0.9
    data = annots_json(keypoints, 640, 480, "x.png")
    person = data["annots"][0]
    person["keypoints"][0][0] = float("nan")
    person["handl2d"][5][2] = float("inf")
    person["face2d"][20][1] = None  # JSON null
    path = tmp_path / "annots" / "cam03" / "000004.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(data))  # Python writes NaN and Infinity tokens, as some tools do
    with caplog.at_level(logging.WARNING, logger="smplxlite.io.keypoints"):
        read = read_annots(path)
    assert f"{path}: 3 keypoint(s) with NaN, infinite or negative values set to missing" in caplog.text
    for index in (0, 30, 70):
        assert not read[index].any()
    expected = keypoints.copy()
    expected[[0, 30, 70]] = 0.0
    np.testing.assert_allclose(read, expected, atol=5e-4)


def _annots_with(tmp_path, part: str, count: int):
    data = annots_json(random_keypoints(9), 640, 480, "x.png")
    data["annots"][0][part] = data["annots"][0][part][:count] + [[1.0, 2.0, 0.5]] * max(
        0, count - len(data["annots"][0][part])
    )
    path = tmp_path / "annots" / "cam03" / "000004.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize(
    "part, count, expected", [("keypoints", 24, 25), ("handl2d", 20, 21), ("handr2d", 22, 21), ("face2d", 68, 70)]
)
def test_a_wrong_keypoint_count_in_annots_names_the_file_and_part(tmp_path, part, count, expected):
    path = _annots_with(tmp_path, part, count)
    with pytest.raises(
        KeypointsError, match=f"cam03/000004.json: '{part}' has {count} keypoints, expected {expected}"
    ) as error:
        read_annots(path)
    assert str(path) in str(error.value)


@pytest.mark.parametrize(
    "part, values, message",
    [
        ("pose_keypoints_2d", 54, "'pose_keypoints_2d' has 18 keypoints, expected 25"),  # OpenPose's COCO-18 model
        ("hand_left_keypoints_2d", 62, r"'hand_left_keypoints_2d' has 62 values, expected 63 \(21 keypoints x 3\)"),
        ("face_keypoints_2d", 200, r"'face_keypoints_2d' has 200 values, expected 210 \(70 keypoints x 3\)"),
    ],
)
def test_a_wrong_keypoint_count_in_openpose_json_is_an_error(tmp_path, part, values, message):
    data = openpose_json(random_keypoints(10))
    data["people"][0][part] = [1.0] * values
    path = tmp_path / "000001_keypoints.json"
    path.write_text(json.dumps(data))
    with pytest.raises(KeypointsError, match=f"000001_keypoints.json: {message}"):
        read_openpose(path)


def test_missing_unreadable_and_empty_files_are_errors(tmp_path):
    with pytest.raises(KeypointsError, match="nothing.json: keypoint file not found"):
        read_annots(tmp_path / "nothing.json")
    (tmp_path / "broken.json").write_text('{"annots": [')
    with pytest.raises(KeypointsError, match="broken.json: not valid JSON"):
        read_annots(tmp_path / "broken.json")
    (tmp_path / "other.json").write_text('{"people": []}')
    with pytest.raises(
        KeypointsError, match="other.json: expected an EasyMocap annots object with an 'annots' list, or"
    ):
        read_annots(tmp_path / "other.json")
    with pytest.raises(NoPersonError, match="other.json: no person in the file"):
        read_openpose(tmp_path / "other.json")
    (tmp_path / "nobody.json").write_text('{"filename": "x.png", "height": 4, "width": 4, "annots": []}')
    with pytest.raises(NoPersonError, match="nobody.json: no person"):
        read_annots(tmp_path / "nobody.json")
    (tmp_path / "k3d.json").write_text("[]")
    with pytest.raises(NoPersonError, match="k3d.json: no person"):
        read_keypoints3d(tmp_path / "k3d.json")


def test_keypoints3d_files_as_easymocap_writes_them_read_into_our_order(tmp_path):
    """EasyMocap writes body25 alone, body and hands (67) or body, hands and 70 face points (137), with or without a
    confidence column, under "id" or "personID"."""
    rng = np.random.default_rng(3)
    ours = np.c_[rng.normal(size=(NUM_KEYPOINTS, 3)), rng.uniform(0.5, 1.0, NUM_KEYPOINTS)]
    face70 = np.zeros((70, 4))
    face70[17:68] = ours[67:]
    for rows, written in ((25, ours[:25]), (67, ours[:67]), (137, np.r_[ours[:67], face70])):
        path = tmp_path / f"{rows}.json"
        path.write_text(json.dumps([{"personID": 4, "keypoints3d": written.tolist()}]))
        read = read_keypoints3d(path, person=4)
        np.testing.assert_allclose(read[: rows if rows < 118 else 118], ours[: min(rows, 118)], atol=1e-12)
        assert not read[min(rows, 118) :].any()  # parts the file lacks are missing
    (tmp_path / "xyz.json").write_text(json.dumps([{"id": 0, "keypoints3d": ours[:, :3].tolist()}]))
    np.testing.assert_allclose(read_keypoints3d(tmp_path / "xyz.json"), np.c_[ours[:, :3], np.ones(NUM_KEYPOINTS)])


def test_annots_as_easymocap_writes_them(tmp_path):
    """A bare list of people, "id" instead of "personID", "keypoints2d" instead of "keypoints"."""
    data = annots_json(random_keypoints(5), 640, 480, "x.png")
    (tmp_path / "ours.json").write_text(json.dumps(data))
    entry = dict(data["annots"][0])
    entry["id"] = entry.pop("personID") + 2
    entry["keypoints2d"] = entry.pop("keypoints")
    (tmp_path / "bare.json").write_text(json.dumps([entry]))
    np.testing.assert_array_equal(read_annots(tmp_path / "bare.json", person=2), read_annots(tmp_path / "ours.json"))


def test_bad_3d_and_smpl_files_are_errors(tmp_path):
    points = np.ones((NUM_KEYPOINTS, 4))
    (tmp_path / "short.json").write_text(json.dumps([{"id": 0, "keypoints3d": points[:117].tolist()}]))
    with pytest.raises(
        KeypointsError,
        match=r"short.json: 'keypoints3d' of person 0 has shape \(117, 4\), expected rows of .* for 25, 67",
    ):
        read_keypoints3d(tmp_path / "short.json")
    (tmp_path / "flat.json").write_text(json.dumps([{"id": 0, "keypoints3d": points[:, :2].tolist()}]))
    with pytest.raises(KeypointsError, match=r"flat.json: 'keypoints3d' of person 0 has shape \(118, 2\)"):
        read_keypoints3d(tmp_path / "flat.json")
    with pytest.raises(KeypointsError, match=r"short.json: no person with id 2 \(present: \[0\]\)"):
        read_keypoints3d(tmp_path / "short.json", person=2)
    entry = {"id": 0, "Rh": [[0.0, 0.1]], "Th": [[0, 0, 0]], "poses": [[0.0] * 9], "shapes": [[0.0] * 10]}
    (tmp_path / "rh.json").write_text(json.dumps([entry]))
    with pytest.raises(KeypointsError, match="rh.json: 'Rh' of person 0 has 2 values, expected 3"):
        read_smpl(tmp_path / "rh.json")
    entry.update(Rh=[[0, 0, 0]], poses=[[0.0] * 10])
    (tmp_path / "poses.json").write_text(json.dumps([entry]))
    with pytest.raises(KeypointsError, match="poses.json: 'poses' of person 0 has 10 values, expected a multiple of 3"):
        read_smpl(tmp_path / "poses.json")
    del entry["shapes"]
    (tmp_path / "shapes.json").write_text(json.dumps([entry]))
    with pytest.raises(KeypointsError, match="shapes.json: person 0 has no 'shapes'"):
        read_smpl(tmp_path / "shapes.json")
    entry.update(poses=[[0.0] * 9], shapes=[[0.0] * 10])
    (tmp_path / "no_expression.json").write_text(json.dumps([entry]))
    assert read_smpl(tmp_path / "no_expression.json").expression.shape == (0,)  # SMPL files have none


def test_writers_refuse_a_wrong_shape_and_leave_nothing(tmp_path):
    with pytest.raises(ValueError, match=r"expected shape \(118, 3\), got \(117, 3\)"):
        write_annots(tmp_path / "a.json", np.zeros((117, 3)), 640, 480, "x.png")
    with pytest.raises(ValueError, match=r"expected shape \(118, 4\)"):
        write_keypoints3d(tmp_path / "b.json", np.zeros((118, 3)))
    assert list(tmp_path.iterdir()) == []


def test_writers_write_non_finite_keypoints_as_missing_strict_json(tmp_path):
    keypoints = random_keypoints(11)
    keypoints[3] = [np.nan, 5.0, 0.9]
    keypoints[4] = [1.0, 2.0, np.inf]
    write_openpose(tmp_path / "x_keypoints.json", keypoints)
    text = (tmp_path / "x_keypoints.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    read = read_openpose(tmp_path / "x_keypoints.json")
    assert not read[3].any() and not read[4].any()
