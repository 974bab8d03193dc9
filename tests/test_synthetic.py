"""The synthetic capture: a tiny capture and calibration session generated end to end, checked against their own
ground truth; the simulated detector's statistics; the actions' poses; the garments."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import torch

from smplxlite.body import LBS, axis_angle_to_matrix, load_body_model
from smplxlite.body.keypoints import BODY, KEYPOINT_NAMES, NUM_KEYPOINTS
from smplxlite.geometry import Camera
from smplxlite.io.cameras import read_cameras_json
from smplxlite.io.capture import read_capture, validate_capture
from smplxlite.io.images import read_image
from smplxlite.io.keypoints import read_keypoints3d
from smplxlite.io.meshes import read_mesh
from smplxlite.synthetic import ACTIONS, SyntheticSettings, generate_capture
from smplxlite.synthetic.calibration import BoardPose, board_world_vertices, charuco_board
from smplxlite.synthetic.detector import (
    DetectorNoise,
    detect,
    detector_bias,
    detector_keypoints,
    keypoint_carriers,
    read_annots,
)
from smplxlite.synthetic.motion import action_motion
from smplxlite.synthetic.subjects import BOTTOM, SHOES, TOP, dress, garment_weights, subject

pytestmark = pytest.mark.slow
FRAMES = [0, 1, 2]


@pytest.fixture(scope="module")
def settings():
    return SyntheticSettings.from_config({"preset": "tiny"}, seed=5)


@pytest.fixture(scope="module")
def capture(settings, anny_model_file, tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic") / "s01" / "greeting"
    generate_capture(settings, anny_model_file, "s01", "greeting", FRAMES, root)
    return root


@pytest.fixture(scope="module")
def calibration(tiny_calibration):
    return tiny_calibration


def board_faces_camera(spec: dict, pose: BoardPose, camera, max_angle: float = 35.0) -> bool:
    """Whether the board's printed face is turned towards the camera within max_angle degrees and lies wholly in
    view."""
    corners = board_world_vertices(spec, pose)
    front = -pose.rotation[:, 2]
    to_camera = camera.centre - pose.centre
    cosine = front @ to_camera / np.linalg.norm(to_camera)
    if cosine < np.cos(np.radians(max_angle)) or np.any(camera.world_to_camera(corners)[:, 2] <= 0):
        return False
    pixels = camera.project(corners)
    return bool(np.all((pixels >= 0) & (pixels < [camera.width, camera.height])))


def test_capture_is_complete_in_the_design_layout(capture):
    loaded = read_capture(capture)
    validate_capture(loaded, frames=FRAMES)  # every view, of the rig's size, and every background plate
    assert loaded.frames == FRAMES and len(loaded.rig.stereo_pairs) == 2 and loaded.rig.projectors
    cameras = read_cameras_json(capture / "gt" / "cameras.json")
    assert set(cameras) == set(loaded.rig.cameras)
    for frame in FRAMES:
        assert (capture / "gt" / "meshes" / f"{frame:06d}.ply").is_file()
        for name in loaded.rig.cameras_with_role("rgb"):
            assert read_annots(capture / "annots" / name / f"{frame:06d}.json").shape == (NUM_KEYPOINTS, 3)
    assert (capture / "contact_sheet.png").is_file() and (capture / "gt" / "clothed_rest.obj").is_file()
    assert not list(capture.parent.glob(".*partial*"))  # nothing half-written left beside it


def test_masks_cover_the_projected_ground_truth_mesh(capture):
    cameras = read_cameras_json(capture / "gt" / "cameras.json")
    mesh = read_mesh(capture / "gt" / "meshes" / "000001.ply")
    for name, camera in cameras.items():
        mask = read_image(capture / "gt" / "masks" / name / "000001.png")[..., 0] > 0.5
        # fingers are about a pixel wide here, so pixel-centre rays can pass beside them: allow one pixel
        mask = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
        pixels = np.round(camera.project(mesh.vertices)).astype(int)
        inside = (
            (pixels[:, 0] >= 0) & (pixels[:, 0] < camera.width) & (pixels[:, 1] >= 0) & (pixels[:, 1] < camera.height)
        )
        assert inside.mean() > 0.9, name  # a raised hand may leave the frame, as in real captures
        # every vertex projects into the silhouette
        assert mask[pixels[inside, 1], pixels[inside, 0]].mean() > 0.99, name


def test_annots_are_the_detectors_own_keypoints_with_noise(capture, settings):
    cameras = read_cameras_json(capture / "gt" / "cameras.json")
    errors = []
    for frame in FRAMES:
        points = read_keypoints3d(capture / "gt" / "detector_keypoints3d" / f"{frame:06d}.json")[:, :3]
        model = read_keypoints3d(capture / "gt" / "keypoints3d" / f"{frame:06d}.json")[:, :3]
        offset = np.linalg.norm(points - model, axis=1)
        # the detector's definition sits off the body model's by its fixed bias (RMS 2 cm body, 5 mm details)
        assert np.sqrt(np.mean(offset[BODY] ** 2)) == pytest.approx(settings.detector.bias, rel=0.5)
        assert np.sqrt(np.mean(offset[BODY.stop :] ** 2)) == pytest.approx(settings.detector.bias_detail, rel=0.5)
        for name, camera in cameras.items():
            if camera.role != "rgb":
                continue
            annots = read_annots(capture / "annots" / name / f"{frame:06d}.json")
            found = annots[:, 2] > 0.5
            errors.append(np.linalg.norm(annots[found, :2] - camera.project(points[found]), axis=1))
    errors = np.concatenate(errors)
    # a 2-D Gaussian of sigma s has median radius s sqrt(2 ln 2) = 1.18 s; outliers and swaps sit in the tail
    assert np.median(errors) < 1.5 * settings.detector.pixel_noise
    assert len(errors) > 0.5 * len(FRAMES) * 4 * NUM_KEYPOINTS


def test_body_parameters_reproduce_the_ground_truth_keypoints(capture, anny_model_file):
    body = load_body_model(anny_model_file)
    lbs = LBS(body, dtype=torch.float64)
    params = json.loads((capture / "gt" / "body" / "000002.json").read_text())[0]
    output = lbs(
        betas=torch.tensor(params["shapes"], dtype=torch.float64),
        expression=torch.tensor(params["expression"], dtype=torch.float64),
        pose=torch.tensor([params["pose"]], dtype=torch.float64),
        translation=torch.tensor([params["translation"]], dtype=torch.float64),
    )
    keypoints = np.array(json.loads((capture / "gt" / "keypoints3d" / "000002.json").read_text())[0]["keypoints3d"])[
        :, :3
    ]
    assert np.abs(lbs.keypoints(output)[0].numpy() - keypoints).max() < 1e-5
    # EasyMocap's Rh, Th: the pose without its root, rotated about the body frame's origin, then translated
    easymocap = lbs(
        betas=output.v_shaped.new_tensor(params["shapes"]),
        expression=output.v_shaped.new_tensor(params["expression"]),
        pose=output.v_shaped.new_tensor(params["poses"]).reshape(1, -1, 3),
    )
    rotation = cv2.Rodrigues(np.array(params["Rh"][0]))[0]
    moved = easymocap.vertices[0].numpy() @ rotation.T + np.array(params["Th"][0])
    assert np.abs(moved - output.vertices[0].numpy()).max() < 1e-6


def test_charuco_corners_are_found_where_the_board_faces_the_camera(calibration, settings):
    spec = settings.preset.board
    board = charuco_board(spec)
    detector = cv2.aruco.CharucoDetector(board)
    cameras = read_cameras_json(calibration / "gt" / "cameras.json")
    poses = [
        BoardPose(np.array(p["rotation"]), np.array(p["centre"]))
        for p in json.loads((calibration / "gt" / "board_poses.json").read_text())
    ]
    corners_3d = board.getChessboardCorners()
    centre = np.array([spec["squares_x"], spec["squares_y"], 0.0]) * spec["square_length"] / 2
    facing, found, errors = 0, 0, []
    for name, camera in cameras.items():
        for k, pose in enumerate(poses):
            if not board_faces_camera(spec, pose, camera):
                continue
            facing += 1
            image = cv2.imread(str(calibration / "charuco" / name / f"{k:06d}.png"), cv2.IMREAD_GRAYSCALE)
            corners, ids, *_ = detector.detectBoard(image)
            if ids is not None and len(ids) >= 0.5 * len(corners_3d):
                found += 1
                world = (corners_3d[ids.ravel()] - centre) @ pose.rotation.T + pose.centre
                errors.append(np.linalg.norm(corners.reshape(-1, 2) - camera.project(world), axis=1))
    assert facing >= 10 and found >= 0.9 * facing
    assert np.median(np.concatenate(errors)) < 0.5  # the rendered board sits where the ground truth says


def test_the_floor_board_lies_face_up_at_the_origin_in_the_view_floor_yaml_names(calibration, settings):
    from smplxlite.io.capture import Board, read_floor

    floor = read_floor(calibration / "floor.yaml", None)
    assert floor.view == settings.preset.calibration_views and floor.board == Board(**settings.preset.floor_board)
    truth = json.loads((calibration / "gt" / "floor_pose.json").read_text())
    pose = BoardPose(np.array(truth["rotation"]), np.array(truth["centre"]))
    assert np.allclose(pose.centre, 0.0) and np.allclose(pose.rotation @ [0.0, 0.0, -1.0], [0.0, 1.0, 0.0])
    spec = settings.preset.floor_board
    board = charuco_board(spec)
    detector = cv2.aruco.CharucoDetector(board)
    centre = np.array([spec["squares_x"], spec["squares_y"], 0.0]) * spec["square_length"] / 2
    errors = []
    for name, camera in read_cameras_json(calibration / "gt" / "cameras.json").items():
        image = cv2.imread(str(calibration / "charuco" / name / f"{floor.view:06d}.png"), cv2.IMREAD_GRAYSCALE)
        corners, ids, *_ = detector.detectBoard(image)
        if ids is not None:
            world = (board.getChessboardCorners()[ids.ravel()] - centre) @ pose.rotation.T + pose.centre
            assert np.allclose(world[:, 1], 0.0)  # on the floor
            errors.append(np.linalg.norm(corners.reshape(-1, 2) - camera.project(world), axis=1))
    assert len(errors) == len(settings.rig().cameras)  # every camera of the tiny rig finds some of its corners
    assert np.median(np.concatenate(errors)) < 0.5


def test_ir_stereo_pair_gives_valid_disparity_on_the_person(capture):
    rig = read_capture(capture).rig
    cameras = read_cameras_json(capture / "gt" / "cameras.json")
    left_name, right_name = rig.stereo_pairs[0]
    left, right = cameras[left_name], cameras[right_name]
    rotation = right.R @ left.R.T
    translation = right.t - rotation @ left.t
    size = (left.width, left.height)
    r1, r2, p1, p2, *_ = cv2.stereoRectify(
        left.K, left.dist, right.K, right.dist, size, rotation, translation.reshape(3, 1), alpha=0
    )
    maps = [
        cv2.initUndistortRectifyMap(c.K, c.dist, r, p, size, cv2.CV_32FC1)
        for c, r, p in ((left, r1, p1), (right, r2, p2))
    ]
    images = [
        cv2.imread(str(capture / "ir" / name / "000001.png"), cv2.IMREAD_GRAYSCALE) for name in (left_name, right_name)
    ]
    rectified = [cv2.remap(image, *m, cv2.INTER_LINEAR) for image, m in zip(images, maps)]
    mask = cv2.imread(str(capture / "gt" / "masks" / left_name / "000001.png"), cv2.IMREAD_GRAYSCALE)
    foreground = cv2.remap(mask, *maps[0], cv2.INTER_NEAREST) > 127
    foreground = cv2.erode(foreground.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)  # borders mix depths
    matcher = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=48,
        blockSize=7,
        P1=8 * 49,
        P2=32 * 49,
        uniquenessRatio=10,
        speckleWindowSize=50,
        speckleRange=2,
    )
    disparity = matcher.compute(*rectified).astype(np.float32) / 16
    assert foreground.sum() > 300 and (disparity[foreground] > 0).mean() >= 0.8


# the easy detector's settings other than its rates (config/detectors/easy.yaml)
EASY = dict(
    occluded_error=0.0,
    confidence_visible=(8.0, 2.0),
    confidence_occluded=(2.0, 6.0),
    limb_swap=0.0,
    bias=0.0,
    bias_detail=0.0,
)


def test_detector_statistics_match_the_configured_rates():
    rng = np.random.default_rng(0)
    noise = DetectorNoise(pixel_noise=2.0, dropout=0.1, occluded_detected=0.2, swap=0.05, outlier=0.05, **EASY)
    camera = Camera(K=[[500, 0, 320], [0, 500, 240], [0, 0, 1]], t=[0, 0, 3.0], width=640, height=480)
    points = np.c_[rng.uniform(-0.5, 0.5, (NUM_KEYPOINTS, 2)), np.zeros(NUM_KEYPOINTS)]
    visible = rng.random(NUM_KEYPOINTS) < 0.8
    views = [detect(points, visible, camera, noise, rng) for _ in range(2000)]
    unswapped = [v for v in views if not v.swapped]
    reported = np.array([v.keypoints[:, 2] > 0 for v in unswapped])
    outlier = np.array([v.outlier for v in unswapped])
    truth = camera.project(points)
    clean_error = np.concatenate(
        [(v.keypoints[:, :2] - truth)[(v.keypoints[:, 2] > 0) & ~v.outlier & visible] for v in unswapped]
    )

    def close(measured, expected, trials):  # within 4 binomial standard deviations
        return abs(measured - expected) < 4 * np.sqrt(expected * (1 - expected) / trials)

    assert close(np.mean([v.swapped for v in views]), 0.05, len(views))
    assert close(1 - reported[:, visible].mean(), 0.1, reported[:, visible].size)
    assert close(reported[:, ~visible].mean(), 0.2, reported[:, ~visible].size)
    assert close(outlier[reported].mean(), 0.05, reported.sum())
    assert np.std(clean_error) == pytest.approx(2.0, rel=0.05)


def _hidden_views(noise: DetectorNoise, views: int = 3000, hidden: float = 0.25):
    """Detections of points on a plane, a fraction `hidden` of them hidden, in `views` views: (detections, visible,
    truth pixels)."""
    rng = np.random.default_rng(0)
    camera = Camera(K=[[500, 0, 320], [0, 500, 240], [0, 0, 1]], t=[0, 0, 3.0], width=640, height=480)
    points = np.c_[rng.uniform(-0.5, 0.5, (NUM_KEYPOINTS, 2)), np.zeros(NUM_KEYPOINTS)]
    visible = rng.random(NUM_KEYPOINTS) >= hidden
    return [detect(points, visible, camera, noise, rng) for _ in range(views)], visible, camera.project(points)


def _confidence_separation(detections, visible) -> float:
    """How well confidence tells seen from hidden reported keypoints: the probability that a seen one is more
    confident than a hidden one (the area under the ROC curve; 0.5: not at all, 1: exactly)."""
    confidence = np.array([d.keypoints[:, 2] for d in detections if not d.swapped and d.limb_swapped is None])
    outlier = np.array([d.outlier for d in detections if not d.swapped and d.limb_swapped is None])
    reported = (confidence > 0) & ~outlier
    seen, hidden = confidence[reported & visible], confidence[reported & ~visible]
    ranks = np.argsort(np.argsort(np.r_[seen, hidden]))
    return float((ranks[: len(seen)].sum() - len(seen) * (len(seen) - 1) / 2) / (len(seen) * len(hidden)))


def test_the_default_detector_guesses_hidden_keypoints_and_its_confidence_does_not_reveal_them():
    real = DetectorNoise()
    detections, visible, truth = _hidden_views(real)
    plain = [d for d in detections if not d.swapped and d.limb_swapped is None]
    reported = np.array([(d.keypoints[:, 2] > 0) & ~d.outlier for d in plain])
    errors = np.concatenate([np.linalg.norm(d.keypoints[:, :2] - truth, axis=1)[r] for d, r in zip(plain, reported)])
    hidden = np.concatenate([~visible[r] for r in reported])
    assert reported[:, ~visible].mean() == pytest.approx(real.occluded_detected, abs=0.02)
    # a guess is off by 5 % of the box height per axis (a 2-D Gaussian's median radius is 1.18 sigma): tens of
    # pixels at the paper's resolution, where a seen keypoint is off by 1.5 px
    box_height = 1.2 * np.ptp(truth[:, 1])
    assert np.median(errors[hidden]) == pytest.approx(1.18 * real.occluded_error * box_height, rel=0.15)
    assert np.median(errors[~hidden]) == pytest.approx(1.18 * real.pixel_noise, rel=0.15)
    assert _confidence_separation(detections, visible) < 0.85
    easy, easy_visible, _ = _hidden_views(DetectorNoise(occluded_detected=0.1, **EASY))
    assert _confidence_separation(easy, easy_visible) > 0.98


def test_the_default_detector_swaps_single_limbs_at_its_rate():
    noise = DetectorNoise(swap=0.0, limb_swap=0.2, outlier=0.0, dropout=0.0)
    detections, _, truth = _hidden_views(noise, views=1000, hidden=0.0)
    limbs = [d.limb_swapped for d in detections]
    assert np.mean([limb is not None for limb in limbs]) == pytest.approx(0.2, abs=0.05)
    assert {"arms", "legs"} == {limb for limb in limbs if limb}
    names = list(KEYPOINT_NAMES)
    arms = next(d for d in detections if d.limb_swapped == "arms").keypoints[:, :2]
    # the arms and their hands trade sides; the legs stay
    for left, right in (("left_wrist", "right_wrist"), ("left_hand_index_4", "right_hand_index_4")):
        assert np.linalg.norm(arms[names.index(left)] - truth[names.index(right)]) < 10
    assert np.linalg.norm(arms[names.index("left_knee")] - truth[names.index("left_knee")]) < 10


def test_detector_keypoints_carry_their_bias_with_the_pose(anny_model_file):
    body = load_body_model(anny_model_file)
    lbs = LBS(body, dtype=torch.float64)
    carriers = keypoint_carriers(np.asarray(body.keypoint_regressor), np.asarray(body.weights))
    names = list(KEYPOINT_NAMES)
    joints = [str(name) for name in body.joint_names]
    assert joints[carriers[names.index("left_knee")]].startswith("lowerleg01.L")
    bias = detector_bias(DetectorNoise(), np.random.default_rng([0, 9]))
    assert np.sqrt(np.mean(np.sum(bias[:25] ** 2, axis=1))) == pytest.approx(0.02, rel=0.3)
    pose = torch.zeros(1, lbs.num_joints, 3, dtype=torch.float64)
    pose[0, 0] = torch.tensor([0.0, np.pi / 2, 0.0])  # the whole body turned a quarter about the vertical
    rest, turned = lbs(), lbs(pose=pose)
    at_rest = detector_keypoints(lbs.keypoints(rest)[0].numpy(), rest.transforms[0].numpy(), carriers, bias)
    posed = detector_keypoints(lbs.keypoints(turned)[0].numpy(), turned.transforms[0].numpy(), carriers, bias)
    rotation = turned.transforms[0, 0, :3, :3].numpy()
    # the detector's points turn with the body: its offsets are fixed in the body's frame, not the world's
    origin = turned.transforms[0, 0, :3, 3].numpy()
    assert np.allclose(posed, at_rest @ rotation.T + origin, atol=1e-6)


@pytest.fixture(scope="module")
def posed(anny_model_file):
    body = load_body_model(anny_model_file)
    lbs = LBS(body, dtype=torch.float64)
    joints = body.J_regressor @ body.v_template
    names = [str(n) for n in body.joint_names]
    index = {name: k for k, name in enumerate(KEYPOINT_NAMES)}

    def keypoints(action: str, frames: int = 12) -> dict[str, np.ndarray]:
        motion = action_motion(
            action, names, joints, body.meta["expression_components"], frames, np.random.default_rng(0)
        )
        output = lbs(
            pose=torch.as_tensor(motion.rotations),
            expression=torch.as_tensor(motion.expression),
            translation=torch.as_tensor(motion.translation),
        )
        points = lbs.keypoints(output).numpy()
        return {name: points[:, k] for name, k in index.items()}, motion

    return keypoints


def test_every_action_poses_the_body_within_its_joint_limits(posed):
    for action in ACTIONS:
        k, motion = posed(action)
        assert np.allclose(np.linalg.det(motion.rotations), 1.0) and np.all(np.isfinite(motion.translation)), action
        for side in ("left", "right"):  # elbows and knees never bend backwards past straight by much
            upper, joint, lower = k[f"{side}_shoulder"], k[f"{side}_elbow"], k[f"{side}_wrist"]
            length = np.linalg.norm(upper - joint, axis=1) + np.linalg.norm(joint - lower, axis=1)
            assert np.all(np.linalg.norm(upper - lower, axis=1) <= length + 1e-9), action
        assert np.all(k["nose"][:, 1] > k["mid_hip"][:, 1] + 0.3), action  # upright


def test_actions_do_what_their_names_say(posed):
    greeting, _ = posed("greeting")
    assert np.all(greeting["right_wrist"][:, 1] > greeting["nose"][:, 1])  # waving hand above the head
    assert np.all(greeting["left_wrist"][:, 1] < greeting["mid_hip"][:, 1] + 0.1)
    stretching, _ = posed("stretching")
    assert np.all(
        np.minimum(stretching["right_wrist"][:, 1], stretching["left_wrist"][:, 1]) > stretching["nose"][:, 1]
    )
    walking, motion = posed("walking")
    assert motion.translation[-1, 2] - motion.translation[0, 2] > 1.0
    stride = walking["left_ankle"][:, 2] - walking["right_ankle"][:, 2]
    assert stride.max() > 0.2 and stride.min() < -0.2  # the feet take turns in front
    eating, _ = posed("eating")
    mouth = eating["face_inner_lip_2"]
    assert np.linalg.norm(eating["right_hand_middle_1"] - mouth, axis=1).min() < 0.2
    phoning, _ = posed("phoning")
    assert np.linalg.norm(phoning["right_wrist"] - phoning["right_ear"], axis=1).max() < 0.2
    turning, motion = posed("turning_around", frames=8)
    facing = np.array([r[0] @ [0, 0, 1.0] for r in motion.rotations])
    assert facing[:, 2].min() < -0.9  # faces backwards halfway through


def test_garments_cover_the_body_outward(anny_model_file):
    body = load_body_model(anny_model_file)
    from smplxlite.mesh import vertex_normals

    vertices = body.v_template
    normals = vertex_normals(torch.as_tensor(vertices), torch.as_tensor(body.f)).numpy()
    joints = body.J_regressor @ vertices
    for name in ("s01", "s03"):
        garments = dress(body, subject(name), vertices, normals, joints)
        for label in (TOP, BOTTOM, SHOES):
            assert (garments.labels == label).sum() > 300, (name, label)
        top = garments.labels == TOP
        assert np.all((garments.offsets[top] * normals[top]).sum(1) > 0.009)
    skirt = dress(body, subject("s03"), vertices, normals, joints)
    bottom = skirt.labels == BOTTOM
    names = [str(n) for n in body.joint_names]
    low = bottom & (vertices[:, 1] < joints[names.index("lowerleg01.L"), 1] + 0.05)
    high = bottom & (vertices[:, 1] > joints[names.index("upperleg01.L"), 1] - 0.02)
    flare = np.linalg.norm(skirt.offsets, axis=1)
    assert flare[low].mean() > flare[high].mean() + 0.05  # the skirt widens towards its hem


def test_loose_garments_move_with_the_pose_by_centimetres_and_stay_joined_to_the_skin(anny_model_file):
    body = load_body_model(anny_model_file)
    from smplxlite.mesh import adjacency, vertex_normals

    lbs = LBS(body, dtype=torch.float64)
    person = subject("s02")  # long sleeves over the elbows
    betas = torch.as_tensor(person.betas(body.num_shape)[None])
    vertices = lbs(betas=betas).v_shaped[0].numpy()
    joints = body.J_regressor @ vertices
    garments = dress(body, person, vertices, vertex_normals(vertices, body.f), joints)
    tight = np.asarray(body.weights, dtype=np.float64)
    assert np.array_equal(garment_weights(body, garments, vertices, 0.0), tight)
    weights = garment_weights(body, garments, vertices, 0.15)
    assert np.allclose(weights.sum(1), 1.0) and weights.min() >= 0
    loose = (garments.labels == TOP) | (garments.labels == BOTTOM)
    assert np.array_equal(weights[~loose], tight[~loose])
    assert np.abs(weights[loose] - tight[loose]).sum(1).max() > 0.5  # some cloth is far from its bones' weights

    names = [str(n) for n in body.joint_names]
    pose = np.zeros((len(names), 3))
    pose[names.index("lowerarm01.L")] = [np.pi / 2, 0, 0]  # the left elbow bent by a right angle
    pose[names.index("upperarm01.R")] = [0, 0, np.pi / 3]  # the right arm raised
    for rotation_vectors, bent in ((np.zeros_like(pose), False), (pose, True)):
        output = lbs(betas=betas, pose=axis_angle_to_matrix(torch.as_tensor(rotation_vectors))[None])
        clothed = output.v_shaped + torch.as_tensor(garments.offsets)[None]
        posed_tight = lbs.repose(clothed, output)[0].numpy()
        posed_loose = lbs.repose(clothed, output, torch.as_tensor(weights))[0].numpy()
        moved = np.linalg.norm(posed_loose - posed_tight, axis=1)
        if not bent:
            assert moved.max() < 1e-6  # in the rest pose loose and tight clothes are the same surface
            continue
        assert moved[~loose].max() < 1e-6
        assert 0.01 < moved.max() < 0.08, moved.max()  # centimetres at the bends, not a garment flying off
        edges = adjacency(np.asarray(body.f), len(vertices)).tocoo()
        length = lambda v: np.linalg.norm(v[edges.row] - v[edges.col], axis=1)  # noqa: E731
        stretch = length(posed_loose) / length(posed_tight)
        seam = loose[edges.row] != loose[edges.col]  # the edges between a garment and skin or shoes
        assert 0.5 < stretch[seam].min() and stretch[seam].max() < 1.5, (stretch[seam].min(), stretch[seam].max())
