"""ChArUco calibration of a multi-camera rig: detection, per-camera intrinsics, a pose graph for the extrinsics,
and a joint bundle adjustment of every camera and board pose over all board observations.

Board frame (cv2.aruco): x along the squares' columns, y down their rows, z = 0 on the board, metres, so the board's
printed lengths give the metric scale; z points into the board, away from its printed face. Cameras follow
docs/architecture.md (x_cam = R x_world + t).

World frames (settings.anchor): 'floor' is a floor-aligned, y-up world from a board lying flat on the floor, printed
face up (FLOOR_AXES); 'camera' the reference camera's frame; 'board' the board's frame at one view.
"""

from __future__ import annotations

import logging
from collections import defaultdict, deque
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix
from scipy.spatial.transform import Rotation

from smplxlite.errors import SmplxliteError
from smplxlite.geometry import Camera, distort
from smplxlite.io.capture import Board
from smplxlite.settings import schema_settings

log = logging.getLogger(__name__)
# OpenCV distortion models by name: which of (k1, k2, p1, p2, k3) are estimated
DISTORTION_MODELS = {"none": 0, "k1": 1, "k1k2": 2, "k1k2p1p2": 4, "k1k2p1p2k3": 5}
# the floor world's axes in the floor board's frame, rows x, y, z: x along the board's columns, y up along its
# printed normal (-z: the board's z points into the floor), z along its rows; det = +1, so right-handed
FLOOR_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
# corners a camera needs in the floor view to give the floor board's first pose (cv2.solvePnP, planar IPPE)
_PNP_CORNERS = 4


class CalibrationError(SmplxliteError):
    """Calibration failed for named cameras; `problems` lists one line per camera."""

    def __init__(self, where: str, problems: list[str]):
        self.problems = problems
        super().__init__(f"{where}: calibration failed:\n  " + "\n  ".join(problems))


@schema_settings("calibration")
class CalibrationSettings:
    """method: 'charuco' (calibrate from the session's board views) or 'import' (read its cameras.json or EasyMocap
    intri.yml + extri.yml); distortion: a key of DISTORTION_MODELS; min_corners: corners a camera needs over all its
    views;
    min_views: views of the board a camera needs; min_view_corners: corners for a view to count (they must not lie on
    one line, see `usable_views`); max_rms: largest
    RMS reprojection error (pixels) accepted per camera, and by the floor view; anchor: 'floor' (the world is the
    floor board's, turned y up: see `floor_pose` and `reframe_to_floor`), 'camera' (the world is
    `reference_camera`'s frame, the first camera when None) or 'board' (the world is the board's frame at view
    `board_view`); robust_scale:
    pixels beyond which the bundle adjustment's Huber loss turns linear; max_iterations: its iteration limit."""

    method: str
    distortion: str
    min_corners: int
    min_views: int
    min_view_corners: int
    max_rms: float
    anchor: str
    reference_camera: str | None
    board_view: int
    robust_scale: float
    max_iterations: int


@dataclass
class Observation:
    """Corners of the board seen in one view: ids (M,) of cv2.aruco's chessboard corners, pixels (M, 2)."""

    ids: np.ndarray
    pixels: np.ndarray


@dataclass
class FloorView:
    """The view of a board lying flat on the floor, printed face up: `view` its number in the session, `board` that
    board, `observations` its corners by camera (the cameras that found none left out)."""

    view: int
    board: Board
    observations: dict[str, Observation]


@dataclass
class CalibrationResult:
    """cameras by name; board_poses: {view: (R (3, 3), t (3,)) board-to-world}; report: per camera views, corners
    and RMS / max reprojection error in pixels; floor: with anchor 'floor', the floor view's view, corners per
    camera, rms_px and max_px (empty otherwise)."""

    cameras: dict[str, Camera]
    board_poses: dict[int, tuple[np.ndarray, np.ndarray]]
    report: dict[str, dict] = field(default_factory=dict)
    floor: dict = field(default_factory=dict)


def charuco_board(board: Board) -> "cv2.aruco.CharucoBoard":
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, board.dictionary))
    return cv2.aruco.CharucoBoard(
        (board.squares_x, board.squares_y), board.square_length, board.marker_length, dictionary
    )


def detect_corners(
    image: np.ndarray, board: "cv2.aruco.CharucoBoard", K: np.ndarray | None = None, dist: np.ndarray | None = None
) -> Observation | None:
    """ChArUco corners in a grey uint8 image (H, W); with intrinsics, OpenCV refines the corners with the lens
    model (the second pass). None when no corner is found."""
    parameters = cv2.aruco.CharucoParameters()
    if K is not None:
        parameters.cameraMatrix = K
        parameters.distCoeffs = np.zeros(5) if dist is None else dist
    detector = cv2.aruco.CharucoDetector(board, parameters)
    corners, ids, *_ = detector.detectBoard(image)
    if ids is None or len(ids) == 0:
        return None
    return Observation(ids.reshape(-1).astype(np.int64), corners.reshape(-1, 2).astype(np.float64))


def calibrate_rig(
    observations: dict[str, dict[int, Observation]],
    sizes: dict[str, tuple[int, int]],
    board: Board,
    settings: CalibrationSettings,
    floor: FloorView | None = None,
) -> CalibrationResult:
    """Calibrate every camera of `sizes` ({name: (width, height)}) from its board observations
    ({camera: {view: Observation}}); with settings.anchor 'floor', `floor` (a view not among `observations`) gives
    the world frame. Raises CalibrationError naming the cameras that lack views or corners, do not connect to the
    others, or end above settings.max_rms, and a floor view that is missing, too sparse or above max_rms."""
    cv_board = charuco_board(board)
    object_points = cv_board.getChessboardCorners().astype(np.float64)
    usable = {
        name: usable_views(observations.get(name, {}), object_points, board.square_length, settings.min_view_corners)
        for name in sizes
    }
    problems = []
    for name, views in usable.items():
        corners = sum(len(obs.ids) for obs in views.values())
        if len(views) < settings.min_views or corners < settings.min_corners:
            problems.append(
                f"camera '{name}': {len(views)} usable board views with {corners} corners "
                f"(needs {settings.min_views} views and {settings.min_corners} corners)"
            )
    if settings.anchor == "floor" and floor is None:
        problems.append("calibration.anchor 'floor' needs a view of a board lying on the floor, and none was given")
    if problems:
        raise CalibrationError("ChArUco calibration", problems)
    nonzero = DISTORTION_MODELS[settings.distortion]
    intrinsics, relative = {}, {}
    for name, views in usable.items():
        K, dist, poses = camera_intrinsics(views, object_points, sizes[name], nonzero)
        intrinsics[name] = (K, dist)
        relative[name] = poses
        log.info("camera %s: %d views, initial intrinsics fx %.1f fy %.1f", name, len(views), K[0, 0], K[1, 1])
    reference = settings.reference_camera or next(iter(sizes))
    if reference not in sizes:
        raise CalibrationError("ChArUco calibration", [f"reference camera '{reference}' is not in the rig"])
    extrinsics, board_poses = _pose_graph(relative, reference)
    unconnected = sorted(set(sizes) - set(extrinsics))
    if unconnected:
        raise CalibrationError(
            "ChArUco calibration",
            [
                f"camera '{name}': shares no board view with the cameras connected to '{reference}'"
                for name in unconnected
            ],
        )
    cameras, board_poses, residuals = _bundle_adjust(
        usable,
        object_points,
        sizes,
        intrinsics,
        extrinsics,
        board_poses,
        reference,
        nonzero,
        settings.robust_scale,
        settings.max_iterations,
    )
    floor_report = {}
    if settings.anchor == "board":
        cameras, board_poses = _anchor_to_board(cameras, board_poses, settings.board_view)
    elif settings.anchor == "floor":
        R_wb, t_wb, floor_errors = floor_pose(cameras, floor, settings)
        cameras, board_poses = reframe_to_floor(cameras, board_poses, R_wb, t_wb, floor.board)
        everything = np.concatenate(list(floor_errors.values()))
        floor_report = {
            "view": floor.view,
            "corners": {name: int(len(errors)) for name, errors in floor_errors.items()},
            "rms_px": float(np.sqrt(np.mean(everything**2))),
            "max_px": float(everything.max()),
        }
        if floor_report["rms_px"] > settings.max_rms:
            problems.append(
                f"floor view {floor.view}: RMS reprojection error {floor_report['rms_px']:.3f} px exceeds "
                f"calibration.max_rms = {settings.max_rms} px"
            )
    elif settings.anchor != "camera":
        raise ValueError(f"calibration.anchor must be 'floor', 'camera' or 'board', got '{settings.anchor}'")
    report = {}
    for name in sizes:
        errors = residuals[name]
        report[name] = {
            "views": len(usable[name]),
            "corners": int(len(errors)),
            "rms_px": float(np.sqrt(np.mean(errors**2))),
            "max_px": float(errors.max()),
        }
        if report[name]["rms_px"] > settings.max_rms:
            problems.append(
                f"camera '{name}': RMS reprojection error {report[name]['rms_px']:.3f} px exceeds "
                f"calibration.max_rms = {settings.max_rms} px"
            )
    if problems:
        raise CalibrationError("ChArUco calibration", problems)
    return CalibrationResult(cameras, board_poses, report, floor_report)


def usable_views(
    views: dict[int, Observation], object_points: np.ndarray, square: float, min_corners: int
) -> dict[int, Observation]:
    """The views of `views` with at least `min_corners` corners of which at least two lie more than a quarter square
    off their best-fitting line. Corners on one row (or one row and a single corner beside it) leave the view's
    homography undetermined: OpenCV's planar calibration then returns its initial guess unchanged, and the board
    pose of such a view is free to turn about that line."""
    usable = {}
    for view, obs in views.items():
        if len(obs.ids) < min_corners:
            continue
        points = object_points[obs.ids, :2] / square
        centred = points - points.mean(axis=0)
        across = np.linalg.svd(centred, full_matrices=False)[2][1]  # the direction across the best-fitting line
        if np.sum(np.abs(centred @ across) > 0.25) >= 2:
            usable[view] = obs
    return usable


def camera_intrinsics(views: dict[int, Observation], object_points: np.ndarray, size: tuple[int, int], nonzero: int):
    """OpenCV's planar calibration of one camera: K, dist (5,), and {view: (R, t) board-to-camera}."""
    flags = cv2.CALIB_FIX_K3
    if nonzero < 4:
        flags |= cv2.CALIB_ZERO_TANGENT_DIST
    if nonzero < 2:
        flags |= cv2.CALIB_FIX_K2
    if nonzero < 1:
        flags |= cv2.CALIB_FIX_K1
    if nonzero == 5:
        flags &= ~cv2.CALIB_FIX_K3
    order = sorted(views)
    objects = [object_points[views[v].ids].astype(np.float32) for v in order]
    images = [views[v].pixels.astype(np.float32) for v in order]
    width, height = size
    guess = np.array([[float(width), 0, (width - 1) / 2], [0, float(width), (height - 1) / 2], [0, 0, 1]])
    _, K, dist, rvecs, tvecs = cv2.calibrateCamera(
        objects, images, (width, height), guess, np.zeros(5), flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS
    )
    poses = {v: (cv2.Rodrigues(r)[0], t.reshape(3)) for v, r, t in zip(order, rvecs, tvecs)}
    return K, dist.reshape(-1)[:5], poses


def _pose_graph(relative: dict[str, dict[int, tuple]], reference: str):
    """Breadth-first initialisation: the reference camera is the world; a board view seen by a placed camera is
    placed; a camera that sees a placed board view is placed. Returns ({camera: (R, t) world-to-camera},
    {view: (R, t) board-to-world})."""
    cameras = {reference: (np.eye(3), np.zeros(3))}
    boards: dict[int, tuple] = {}
    seen_by = defaultdict(list)
    for name, views in relative.items():
        for view in views:
            seen_by[view].append(name)
    queue = deque([reference])
    while queue:
        name = queue.popleft()
        R_c, t_c = cameras[name]
        for view, (R_cb, t_cb) in relative[name].items():
            if view in boards:
                continue
            boards[view] = (R_c.T @ R_cb, R_c.T @ (t_cb - t_c))  # board-to-world = camera-to-world . board-to-camera
            for other in seen_by[view]:
                if other not in cameras:
                    R_ob, t_ob = relative[other][view]
                    R_wb, t_wb = boards[view]
                    R = R_ob @ R_wb.T
                    cameras[other] = (R, t_ob - R @ t_wb)
                    queue.append(other)
    return cameras, boards


def _bundle_adjust(
    views, object_points, sizes, intrinsics, extrinsics, boards, reference, nonzero, robust_scale, max_iterations
):
    """Joint least squares over every camera's intrinsics (fx, fy, cx, cy and `nonzero` distortion terms) and pose
    (the reference camera's pose fixed: it defines the world) and every board pose, minimising the reprojection
    error of all corners with a Huber loss. Returns (cameras, board poses, {camera: (M,) final errors in pixels})."""
    names = list(sizes)
    board_views = sorted(boards)
    observations = [
        (names.index(name), board_views.index(view), obs.ids, obs.pixels)
        for name in names
        for view, obs in views[name].items()
        if view in boards
    ]
    camera_index = np.concatenate([np.full(len(ids), c) for c, _, ids, _ in observations])
    view_index = np.concatenate([np.full(len(ids), v) for _, v, ids, _ in observations])
    points = np.concatenate([object_points[ids] for _, _, ids, _ in observations])
    pixels = np.concatenate([p for *_, p in observations])
    per_camera = 4 + nonzero + 6
    start = np.zeros(len(names) * per_camera + len(board_views) * 6)
    for c, name in enumerate(names):
        K, dist = intrinsics[name]
        R, t = extrinsics[name]
        start[c * per_camera : (c + 1) * per_camera] = [
            K[0, 0],
            K[1, 1],
            K[0, 2],
            K[1, 2],
            *dist[:nonzero],
            *Rotation.from_matrix(R).as_rotvec(),
            *t,
        ]
    offset = len(names) * per_camera
    for v, view in enumerate(board_views):
        R, t = boards[view]
        start[offset + 6 * v : offset + 6 * v + 6] = [*Rotation.from_matrix(R).as_rotvec(), *t]
    fixed = names.index(reference)

    def unpack(params):
        cams = params[:offset].reshape(len(names), per_camera)
        boards_ = params[offset:].reshape(len(board_views), 6)
        return cams, boards_

    def residuals(params):
        cams, boards_ = unpack(params)
        world = Rotation.from_rotvec(boards_[view_index, :3]).apply(points) + boards_[view_index, 3:]
        cam = cams[camera_index]
        local = Rotation.from_rotvec(cam[:, 4 + nonzero : 7 + nonzero]).apply(world) + cam[:, 7 + nonzero :]
        return (_distort_project(local, cam[:, :4], cam[:, 4 : 4 + nonzero]) - pixels).ravel()

    sparsity = lil_matrix((2 * len(points), len(start)), dtype=np.uint8)
    rows = np.arange(len(points))
    for k in range(per_camera):
        sparsity[2 * rows, camera_index * per_camera + k] = 1
        sparsity[2 * rows + 1, camera_index * per_camera + k] = 1
    for k in range(6):
        sparsity[2 * rows, offset + view_index * 6 + k] = 1
        sparsity[2 * rows + 1, offset + view_index * 6 + k] = 1
    free = np.ones(len(start), dtype=bool)
    free[fixed * per_camera + 4 + nonzero + np.arange(6)] = False  # the reference camera's pose defines the world

    def free_residuals(values):
        params = start.copy()
        params[free] = values
        return residuals(params)

    before = np.sqrt(np.mean(residuals(start) ** 2))
    jacobian = _forward_difference_jacobian(free_residuals, sparsity.tocsc()[:, free])
    solution = least_squares(
        free_residuals,
        start[free],
        jac=jacobian,
        loss="huber",
        f_scale=robust_scale,
        x_scale="jac",
        method="trf",
        tr_solver="exact",
        max_nfev=max_iterations,
        ftol=1e-12,
        xtol=1e-12,
        gtol=1e-12,
    )
    final = start.copy()
    final[free] = solution.x
    errors = np.linalg.norm(residuals(final).reshape(-1, 2), axis=1)
    log.info(
        "bundle adjustment over %d corners of %d board views: RMS %.3f px -> %.3f px (%s)",
        len(points),
        len(board_views),
        before,
        np.sqrt(np.mean(errors**2)),
        solution.message,
    )
    cams, boards_ = unpack(final)
    cameras = {}
    for c, name in enumerate(names):
        fx, fy, cx, cy = cams[c, :4]
        dist = np.zeros(5)
        dist[:nonzero] = cams[c, 4 : 4 + nonzero]
        R = Rotation.from_rotvec(cams[c, 4 + nonzero : 7 + nonzero]).as_matrix()
        cameras[name] = Camera(
            K=[[fx, 0, cx], [0, fy, cy], [0, 0, 1]],
            R=R,
            t=cams[c, 7 + nonzero :],
            dist=dist,
            width=sizes[name][0],
            height=sizes[name][1],
        )
    poses = {
        view: (Rotation.from_rotvec(boards_[v, :3]).as_matrix(), boards_[v, 3:]) for v, view in enumerate(board_views)
    }
    per_camera_errors = {name: errors[camera_index == c] for c, name in enumerate(names)}
    return cameras, poses, per_camera_errors


def _forward_difference_jacobian(function, pattern):
    """jacobian(values): the dense Jacobian of `function` by forward differences, perturbing at once all columns
    that share no row of the sparsity `pattern` (few evaluations). The grouping depends on the pattern only, so it is
    found once here rather than at every iteration."""
    groups = _column_groups(pattern)
    members = [np.flatnonzero(groups == group) for group in range(groups.max() + 1)]
    rows = [np.flatnonzero(column) for column in pattern.toarray().astype(bool).T]

    def jacobian(values: np.ndarray) -> np.ndarray:
        base = function(values)
        result = np.zeros((len(base), len(values)))
        for columns in members:
            step = 1e-7 * np.maximum(1.0, np.abs(values[columns]))
            shifted = values.copy()
            shifted[columns] += step
            change = function(shifted) - base
            for column, h in zip(columns, step):
                result[rows[column], column] = change[rows[column]] / h
        return result

    return jacobian


def _column_groups(pattern) -> np.ndarray:
    """(n,) group of each column of a sparsity pattern (m, n) such that the columns of one group share no row: a
    greedy colouring in column order. Written out because scipy keeps its own (group_columns) private."""
    pattern = pattern.tocsc()
    groups = np.full(pattern.shape[1], -1)
    occupied: list[np.ndarray] = []  # per group, the rows its columns touch
    for column in range(pattern.shape[1]):
        rows = pattern.indices[pattern.indptr[column] : pattern.indptr[column + 1]]
        group = next((index for index, taken in enumerate(occupied) if not taken[rows].any()), len(occupied))
        if group == len(occupied):
            occupied.append(np.zeros(pattern.shape[0], dtype=bool))
        occupied[group][rows] = True
        groups[column] = group
    return groups


def _distort_project(local: np.ndarray, intrinsics: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """The pinhole with OpenCV's lens model, vectorised over points each with its own camera: local (P, 3) camera
    points, intrinsics (P, 4) fx, fy, cx, cy, dist (P, D) with D <= 5 leading coefficients. Returns (P, 2) pixels."""
    coefficients = np.zeros((8, len(local)))
    coefficients[: dist.shape[1]] = dist.T
    xd, yd = distort(local[:, 0] / local[:, 2], local[:, 1] / local[:, 2], coefficients)
    return np.stack([intrinsics[:, 0] * xd + intrinsics[:, 2], intrinsics[:, 1] * yd + intrinsics[:, 3]], axis=1)


def floor_pose(
    cameras: dict[str, Camera], floor: FloorView, settings: CalibrationSettings
) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """The floor board's pose in the world of `cameras` (held fixed): least squares over its corners in every camera
    that found them (Huber beyond settings.robust_scale pixels), started from each planar PnP solution (both of
    IPPE's) of each camera with at least _PNP_CORNERS corners, keeping the lowest cost. Returns (R (3, 3), t (3,))
    board-to-world in metres and {camera: (M,) reprojection errors in pixels}. Raises CalibrationError naming the
    view and the corners per camera when they are fewer than settings.min_view_corners, lie on one line, or no camera
    has _PNP_CORNERS of them off one line to start from."""
    points = charuco_board(floor.board).getChessboardCorners().astype(np.float64)
    seen = {name: obs for name, obs in floor.observations.items() if name in cameras and len(obs.ids)}
    found = ", ".join(f"{name} {len(obs.ids)}" for name, obs in seen.items()) or "none"
    merged = Observation(
        np.concatenate([obs.ids for obs in seen.values()]) if seen else np.zeros(0, dtype=np.int64),
        np.zeros((sum(len(obs.ids) for obs in seen.values()), 2)),
    )
    square = floor.board.square_length
    # a camera whose corners lie on one line has no planar pose to start from (IPPE returns NaN for it)
    starts = [name for name, obs in seen.items() if usable_views({0: obs}, points, square, _PNP_CORNERS)]
    spread = usable_views({0: merged}, points, square, settings.min_view_corners)
    if not spread or not starts:
        raise CalibrationError(
            "ChArUco calibration",
            [
                f"floor view {floor.view}: too few floor board corners to place the floor (corners per camera: {found};"
                f" needs {settings.min_view_corners} over all cameras, not on one line, and {_PNP_CORNERS} in one"
                " camera, off one line)"
            ],
        )
    names = list(seen)
    ids = np.concatenate([seen[name].ids for name in names])
    pixels = np.concatenate([seen[name].pixels for name in names])
    which = np.concatenate([np.full(len(seen[name].ids), c) for c, name in enumerate(names)])
    rotations = np.stack([cameras[name].R for name in names])
    translations = np.stack([cameras[name].t for name in names])
    lens = np.stack([[cameras[name].K[0, 0], cameras[name].K[1, 1], *cameras[name].K[:2, 2]] for name in names])
    dist = np.stack([np.asarray(cameras[name].dist, dtype=float) for name in names])

    def residuals(params):
        world = Rotation.from_rotvec(params[:3]).apply(points[ids]) + params[3:]
        local = np.einsum("pij,pj->pi", rotations[which], world) + translations[which]
        return (_distort_project(local, lens[which], dist[which]) - pixels).ravel()

    best = None
    for name in starts:
        camera, obs = cameras[name], seen[name]
        _, rvecs, tvecs, _ = cv2.solvePnPGeneric(
            points[obs.ids], obs.pixels, camera.K, np.asarray(camera.dist, dtype=float), flags=cv2.SOLVEPNP_IPPE
        )
        for rvec, tvec in zip(rvecs, tvecs):
            if not (np.all(np.isfinite(rvec)) and np.all(np.isfinite(tvec))):
                continue
            R_cb = cv2.Rodrigues(rvec)[0]  # board-to-camera, then board-to-world
            R_wb, t_wb = camera.R.T @ R_cb, camera.R.T @ (tvec.reshape(3) - camera.t)
            start = np.concatenate([Rotation.from_matrix(R_wb).as_rotvec(), t_wb])
            solution = least_squares(residuals, start, loss="huber", f_scale=settings.robust_scale, method="trf")
            if best is None or solution.cost < best.cost:
                best = solution
    if best is None:
        raise CalibrationError(
            "ChArUco calibration", [f"floor view {floor.view}: no camera gives a pose of the floor board ({found})"]
        )
    errors = np.linalg.norm(residuals(best.x).reshape(-1, 2), axis=1)
    log.info("floor view %d: %d corners (%s), RMS %.3f px", floor.view, len(ids), found, np.sqrt(np.mean(errors**2)))
    per_camera = {name: errors[which == c] for c, name in enumerate(names)}
    return Rotation.from_rotvec(best.x[:3]).as_matrix(), best.x[3:], per_camera


def reframe_to_floor(
    cameras: dict[str, Camera], boards: dict, R_wb: np.ndarray, t_wb: np.ndarray, board: Board
) -> tuple[dict[str, Camera], dict]:
    """Re-express cameras and board poses ({view: (R, t) board-to-world}) in the floor world of a board lying at
    pose (R_wb (3, 3), t_wb (3,), board-to-world, metres) with its printed face up: origin at the centre of its
    squares, x along its columns, y up along its printed normal (the board plane is y = 0), z along its rows
    (FLOOR_AXES); metres, right-handed."""
    centre = np.array([board.squares_x, board.squares_y, 0.0]) * board.square_length / 2
    rotation = FLOOR_AXES @ R_wb.T  # world to floor world: x_floor = rotation x + shift
    shift = -rotation @ t_wb - FLOOR_AXES @ centre
    return _reframe(cameras, boards, rotation, shift)


def _anchor_to_board(cameras: dict[str, Camera], boards: dict, view: int):
    """Re-express everything in the frame of the board at `view` (its origin the first chessboard corner)."""
    if view not in boards:
        raise CalibrationError("ChArUco calibration", [f"calibration.board_view {view} was not seen by any camera"])
    R_wb, t_wb = boards[view]
    return _reframe(cameras, boards, R_wb.T, -R_wb.T @ t_wb)


def _reframe(cameras: dict[str, Camera], boards: dict, rotation: np.ndarray, shift: np.ndarray):
    """Cameras and board poses in the world x_new = rotation (3, 3) x_old + shift (3,), metres."""
    moved = {}
    for name, camera in cameras.items():
        R = camera.R @ rotation.T
        moved[name] = Camera(
            K=camera.K,
            R=R,
            t=camera.t - R @ shift,
            dist=camera.dist,
            width=camera.width,
            height=camera.height,
            role=camera.role,
        )
    poses = {v: (rotation @ R, rotation @ t + shift) for v, (R, t) in boards.items()}
    return moved, poses
