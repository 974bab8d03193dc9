"""Calibration of the tiny synthetic rig against its ground truth, import of given calibrations, bad input.

Thresholds on the tiny rig (400 x 300 pixels, 48 views of a 5 x 4 board of 14 cm squares, each camera seeing 14 to
22): RMS reprojection at most 0.3 px (the demo goal, reached here too: corners are found to about 0.1 px); after a
rigid alignment of the world frames, camera centres within 5 mm, rotations within 0.3 degrees and focal lengths
within 0.5 % (measured with the default radial lens model on seed 0's session: 1.5 mm, 0.13 degrees, 0.15 %, and
over the sessions of seeds 0 to 7 at most 4.95 mm and 0.29 degrees; with the tangential terms as well, 1.9 mm and
0.53 degrees, a principal point 3 px off turning the camera). The demo preset's figures are in
docs/benchmarks.md.

The default world (anchor floor) is the floor board's, which the synthetic session lays at the studio's origin, so
it is compared with the truth directly: up axis within 1 degree and floor height within 1 cm, camera rotations within
the aligned bound of 0.3 degrees, the floor world's own offset from the truth (the rigid transform that best maps the
estimated camera centres onto the true ones) within 0.3 degrees and 10 mm, and so every camera centre within the
sum of the bounds, 15 mm. Measured over the sessions of seeds 0 to 7 (the fixture's is 5): aligned centres at most
1.5 to 4.95 mm and rotations 0.13 to 0.29 degrees per session; up axis 0.03 to 0.11 degrees, floor height 0 to 2.2
mm; the floor world's offset 0.03 to 0.16 degrees and 1.5 to 6.8 mm, camera rotations in it at most 0.18 to 0.29
degrees and centres 5.4 to 12.2 mm. The floor board, 7 to 13 corners per camera at a grazing angle with an RMS of
0.31 to 0.44 px, places the origin along the floor to a few millimetres and the heading to 0.15 degrees (7 mm at
the cameras' 2.65 m), on top of the aligned centres' error.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from smplxlite.calibration import (
    CalibrationError,
    CalibrationSettings,
    calibrate_session,
    import_calibration,
)
from smplxlite.io.cameras import CameraFileError, read_cameras_json, select_cameras, write_cameras_json, write_easymocap
from smplxlite.io.capture import read_rig
from smplxlite.metrics import rigid_alignment

pytestmark = pytest.mark.slow


def align(estimated: dict, truth: dict) -> dict[str, tuple[float, float]]:
    """{camera: (centre error mm, rotation error degrees)} after the rigid transform that best maps the estimated
    camera centres onto the true ones (Kabsch)."""
    names = list(truth)
    a = np.array([estimated[n].centre for n in names])
    b = np.array([truth[n].centre for n in names])
    rotation, translation = rigid_alignment(a, b)
    errors = {}
    for n in names:
        centre = rotation @ estimated[n].centre + translation
        relative = (estimated[n].R @ rotation.T).T @ truth[n].R
        angle = np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1)))
        errors[n] = (float(np.linalg.norm(centre - truth[n].centre) * 1000), float(angle))
    return errors


@pytest.fixture(scope="module")
def calibrated(tiny_calibration):
    return calibrate_session(tiny_calibration, CalibrationSettings())


def test_charuco_calibration_matches_the_ground_truth_rig(calibrated, tiny_calibration):
    cameras, report = calibrated
    truth = read_cameras_json(tiny_calibration / "gt" / "cameras.json")
    assert set(cameras) == set(truth)
    for name, entry in report["cameras"].items():
        assert entry["rms_px"] <= 0.3 and entry["corners"] >= 24, name
        assert cameras[name].role == truth[name].role
    for name, (centre_mm, rotation_deg) in align(cameras, truth).items():
        assert centre_mm < 5 and rotation_deg < 0.3, (name, centre_mm, rotation_deg)
    focal = np.array([cameras[n].K[0, 0] / truth[n].K[0, 0] for n in truth])
    assert np.all(np.abs(focal - 1) < 0.005)
    # metric scale from the board: distances between camera centres within 1 %
    pairs = [(a, b) for a in truth for b in truth if a < b]
    ratios = [
        np.linalg.norm(cameras[a].centre - cameras[b].centre) / np.linalg.norm(truth[a].centre - truth[b].centre)
        for a, b in pairs
    ]
    assert np.mean(ratios) == pytest.approx(1.0, abs=0.01)


def floor_frame_errors(estimated: dict, truth: dict) -> tuple[float, float]:
    """(angle in degrees between the estimated world's up axis and the truth's, height in mm of the estimated floor
    above the true one at the estimated origin), from the rigid alignment of the camera centres."""
    names = list(truth)
    rotation, translation = rigid_alignment(
        np.array([estimated[n].centre for n in names]), np.array([truth[n].centre for n in names])
    )
    up = rotation @ [0.0, 1.0, 0.0]
    return float(np.degrees(np.arccos(np.clip(up[1], -1, 1)))), float(abs(translation[1]) * 1000)


def test_the_default_world_is_the_floor_board_turned_y_up(calibrated, tiny_calibration):
    # the synthetic floor board lies at the studio's origin, so the calibrated world is the truth's (y up, floor at
    # y = 0) without any alignment
    cameras, report = calibrated
    truth = read_cameras_json(tiny_calibration / "gt" / "cameras.json")
    assert report["settings"]["anchor"] == "floor" and report["floor"]["view"] == 48
    assert report["floor"]["rms_px"] <= 0.5 and sum(report["floor"]["corners"].values()) >= 12
    up_deg, floor_mm = floor_frame_errors(cameras, truth)
    assert up_deg < 1.0 and floor_mm < 10.0, (up_deg, floor_mm)
    names = list(truth)
    rotation, translation = rigid_alignment(
        np.array([cameras[n].centre for n in names]), np.array([truth[n].centre for n in names])
    )
    offset_deg = np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1)))
    assert offset_deg < 0.3 and np.linalg.norm(translation) * 1000 < 10.0, (offset_deg, translation)
    for name in truth:
        centre_mm = np.linalg.norm(cameras[name].centre - truth[name].centre) * 1000
        relative = cameras[name].R.T @ truth[name].R
        angle = np.degrees(np.arccos(np.clip((np.trace(relative) - 1) / 2, -1, 1)))
        assert centre_mm < 15 and angle < 0.3, (name, centre_mm, angle)


def test_a_session_without_a_floor_view_stops_named_for_the_floor_anchor(tiny_calibration, tmp_path):
    session = tmp_path / "no_floor"
    shutil.copytree(tiny_calibration, session)
    (session / "floor.yaml").unlink()
    with pytest.raises(CalibrationError, match=r"no_floor: calibration failed:\n  no .*floor.yaml: calibration.anchor"):
        calibrate_session(session, CalibrationSettings())


def test_a_camera_with_too_few_board_views_is_named(tiny_calibration, tmp_path):
    session = tmp_path / "session"
    shutil.copytree(tiny_calibration, session)
    for image in sorted((session / "charuco" / "rgb02").iterdir())[:-1]:
        image.unlink()  # one view left
    with pytest.raises(CalibrationError) as error:
        calibrate_session(session, CalibrationSettings())
    assert any("camera 'rgb02'" in problem and "usable board views" in problem for problem in error.value.problems)


def test_a_calibration_above_the_rms_bound_stops_with_the_cameras_named(tiny_calibration):
    with pytest.raises(
        CalibrationError, match=r"camera 'rgb00': RMS reprojection error .* exceeds calibration.max_rms"
    ):
        calibrate_session(tiny_calibration, CalibrationSettings(max_rms=0.01))


def test_given_calibrations_are_imported_and_must_cover_every_camera(tiny_calibration, tmp_path):
    truth = read_cameras_json(tiny_calibration / "gt" / "cameras.json")
    (tmp_path / "json").mkdir()
    write_cameras_json(tmp_path / "json" / "cameras.json", truth)
    (tmp_path / "yml").mkdir()
    write_easymocap(tmp_path / "yml" / "intri.yml", tmp_path / "yml" / "extri.yml", truth)
    for folder in ("json", "yml"):
        cameras, report = import_calibration(tmp_path / folder)
        assert report["method"] == "import" and set(cameras) == set(truth)
        assert np.allclose(cameras["ir00a"].centre, truth["ir00a"].centre, atol=1e-9)
    with pytest.raises(CameraFileError, match="capture s01/greeting: no calibration for camera.s. rgb09"):
        select_cameras(cameras, [*truth, "rgb09"], "capture s01/greeting")
    (tmp_path / "empty").mkdir()
    with pytest.raises(CalibrationError, match="no cameras.json and no intri.yml"):
        import_calibration(tmp_path / "empty")


def test_an_easymocap_calibration_takes_its_roles_and_sizes_from_the_sessions_rig(tiny_calibration, tmp_path):
    """EasyMocap's own intri.yml / extri.yml hold neither roles nor image sizes: rig.yaml gives both."""
    import cv2

    truth = read_cameras_json(tiny_calibration / "gt" / "cameras.json")
    folder = tmp_path / "easymocap"
    folder.mkdir()
    for name, matrices in (("intri.yml", ("K", "dist")), ("extri.yml", ("R", "T"))):
        storage = cv2.FileStorage(str(folder / name), cv2.FILE_STORAGE_WRITE)
        storage.startWriteStruct("names", cv2.FILE_NODE_SEQ)
        for camera in truth:
            storage.write("", camera)
        storage.endWriteStruct()
        for camera, value in truth.items():
            arrays = {
                "K": value.K,
                "dist": value.dist.reshape(1, -1),
                "R": cv2.Rodrigues(value.R)[0],
                "T": value.t.reshape(3, 1),
            }
            for key in matrices:
                storage.write(f"{key}_{camera}", arrays[key])
        storage.release()
    (folder / "rig.yaml").write_text((tiny_calibration / "rig.yaml").read_text())
    cameras, _ = import_calibration(folder)
    assert {name: camera.role for name, camera in cameras.items()} == {
        name: camera.role for name, camera in truth.items()
    }
    assert {camera.role for camera in cameras.values()} == {"rgb", "ir"}
    assert all(
        (camera.width, camera.height) == (truth[name].width, truth[name].height) for name, camera in cameras.items()
    )


def test_board_anchor_puts_the_chosen_board_view_at_the_origin(tiny_calibration):
    cameras, _ = calibrate_session(
        tiny_calibration, CalibrationSettings(anchor="board", board_view=0, distortion="k1k2")
    )
    truth = read_cameras_json(tiny_calibration / "gt" / "cameras.json")
    poses = json.loads((tiny_calibration / "gt" / "board_poses.json").read_text())
    # camera centres in the board's frame (origin at the first chessboard corner) agree with the truth there
    rotation, centre = np.array(poses[0]["rotation"]), np.array(poses[0]["centre"])
    board = read_rig(tiny_calibration / "rig.yaml").board
    half = np.array([board.squares_x, board.squares_y, 0.0]) * board.square_length / 2
    origin = centre - rotation @ half
    for name in truth:
        expected = rotation.T @ (truth[name].centre - origin)
        assert np.linalg.norm(cameras[name].centre - expected) < 0.03, name


def test_corners_on_one_line_do_not_count():
    from scipy.spatial.transform import Rotation

    from smplxlite.calibration.charuco import Observation, calibrate_rig, charuco_board, usable_views
    from smplxlite.geometry import Camera
    from smplxlite.io.capture import Board

    board = Board(squares_x=7, squares_y=5, square_length=0.1, marker_length=0.0625, dictionary="DICT_4X4_50")
    corners = charuco_board(board).getChessboardCorners().astype(np.float64)  # 6 x 4 inner corners, row-major
    one_row = Observation(np.arange(6), np.zeros((6, 2)))
    row_and_one_beside = Observation(np.array([0, 1, 2, 3, 4, 5, 8]), np.zeros((7, 2)))
    two_rows_of_three = Observation(np.array([0, 1, 2, 6, 7, 8]), np.zeros((6, 2)))
    kept = usable_views({0: one_row, 1: row_and_one_beside, 2: two_rows_of_three}, corners, board.square_length, 6)
    assert list(kept) == [2]

    # one camera, eight tilted views of the whole board and one of a single row: the row neither counts nor
    # spoils the lens (OpenCV's planar calibration returns its initial guess when such a view is among its input)
    camera = Camera(
        K=[[376.0, 0, 199.5], [0, 376.0, 149.5], [0, 0, 1]],
        R=np.eye(3),
        t=np.zeros(3),
        dist=np.array([-0.03, 0.002, 0, 0, 0]),
        width=400,
        height=300,
    )
    rng = np.random.default_rng(0)
    views = {}
    centre = corners.mean(axis=0)
    for view in range(9):
        rotation = Rotation.from_euler("xyz", rng.uniform(-35, 35, 3), degrees=True).as_matrix()
        world = (corners - centre) @ rotation.T + [
            rng.uniform(-0.1, 0.1),
            rng.uniform(-0.1, 0.1),
            rng.uniform(0.9, 1.3),
        ]
        ids = np.arange(6) if view == 8 else np.arange(len(corners))
        views[view] = Observation(ids, camera.project(world[ids]) + rng.normal(0, 0.05, (len(ids), 2)))
    result = calibrate_rig({"cam": views}, {"cam": (400, 300)}, board, CalibrationSettings(anchor="camera"))
    assert result.report["cam"]["views"] == 8
    assert result.cameras["cam"].K[0, 0] == pytest.approx(376.0, rel=0.005)


def test_the_floor_world_puts_the_floor_board_face_up_at_the_origin():
    # sign conventions against the synthetic truth: the studio's cameras, moved into an arbitrary world together
    # with the floor board lying at the studio's origin, come back unchanged
    from scipy.spatial.transform import Rotation

    from smplxlite.calibration.charuco import FLOOR_AXES, _reframe, reframe_to_floor
    from smplxlite.io.capture import Board
    from smplxlite.synthetic import SyntheticSettings
    from smplxlite.synthetic.calibration import floor_pose

    settings = SyntheticSettings.from_config({"preset": "tiny"}, seed=5)
    studio = settings.rig().cameras
    board = Board(**settings.preset.floor_board)
    pose = floor_pose()
    assert np.allclose(pose.rotation @ [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])  # the printed face looks up
    assert np.allclose(FLOOR_AXES @ [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]) and np.linalg.det(FLOOR_AXES) == 1.0
    half = np.array([board.squares_x, board.squares_y, 0.0]) * board.square_length / 2
    rotation = Rotation.from_euler("xyz", [30.0, -70.0, 110.0], degrees=True).as_matrix()
    shift = np.array([0.4, -1.2, 2.5])
    moved, _ = _reframe(studio, {}, rotation, shift)
    R_wb = rotation @ pose.rotation
    t_wb = rotation @ (pose.centre - pose.rotation @ half) + shift
    back, _ = reframe_to_floor(moved, {}, R_wb, t_wb, board)
    for name, camera in studio.items():
        assert np.allclose(back[name].R, camera.R) and np.allclose(back[name].centre, camera.centre), name


def test_a_camera_whose_floor_corners_lie_on_one_line_is_no_start_for_the_floor_pose():
    """A camera that sees the floor board's corners along one row alone has no planar pose (OpenCV's IPPE returns
    NaN for it); the floor pose starts from the cameras that see more and still uses every corner."""
    from smplxlite.calibration.charuco import FloorView, Observation, charuco_board, floor_pose
    from smplxlite.geometry import intrinsics, look_at
    from smplxlite.io.capture import Board

    board = Board(9, 6, 0.25, 0.2, "DICT_4X4_250")
    points = charuco_board(board).getChessboardCorners().astype(np.float64)
    lying = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # board z down into the floor, y up
    offset = np.array([-1.0, 0.0, 0.6])
    world = points @ lying.T + offset
    K = intrinsics(800, 600, 60.0)
    cameras = {
        "wide": look_at([0.0, 2.5, 3.0], [0.0, 0.0, 0.0], K, 800, 600),
        "low": look_at([3.0, 1.8, 1.5], [0.0, 0.0, 0.0], K, 800, 600),
    }
    row = np.flatnonzero(np.isclose(points[:, 1], points[0, 1]))[:5]  # one row of corners
    observations = {
        "wide": Observation(np.arange(len(points)), cameras["wide"].project(world)),
        "low": Observation(row, cameras["low"].project(world[row])),
    }
    settings = CalibrationSettings()
    rotation, translation, errors = floor_pose(cameras, FloorView(7, board, observations), settings)
    np.testing.assert_allclose(rotation, lying, atol=1e-6)
    np.testing.assert_allclose(translation, offset, atol=1e-6)
    assert set(errors) == {"wide", "low"} and max(e.max() for e in errors.values()) < 1e-3
    with pytest.raises(CalibrationError, match="floor view 7: too few floor board corners"):
        floor_pose(cameras, FloorView(7, board, {"low": observations["low"]}), settings)
