"""Calibration sessions of the synthetic rig: a ChArUco board (cv2.aruco's own board image on a plane) held at many
poses in the capture volume and seen by every camera, and a floor board lying at the studio's origin."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

BOARD_PIXELS_PER_SQUARE = 80


@dataclass
class BoardPose:
    """rotation: (3, 3) board-to-world; centre: (3,) world position of the board's centre, metres."""

    rotation: np.ndarray
    centre: np.ndarray


def charuco_board(spec: dict) -> "cv2.aruco.CharucoBoard":
    """The cv2.aruco board of a rig.yaml board spec (squares_x, squares_y, square_length, marker_length, dictionary)."""
    dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, spec["dictionary"]))
    return cv2.aruco.CharucoBoard(
        (spec["squares_x"], spec["squares_y"]), spec["square_length"], spec["marker_length"], dictionary
    )


def board_surface(spec: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The board as a textured quad in its own frame: vertices (4, 3) in the z = 0 plane, metres, x along the
    image's columns and y down its rows with the top-left corner of the squares at 0 (cv2.aruco's board
    coordinates); faces (2, 3); uvs (4, 2); texture (H, W, 3) with a white margin of one square."""
    px = BOARD_PIXELS_PER_SQUARE
    image = charuco_board(spec).generateImage(
        ((spec["squares_x"] + 2) * px, (spec["squares_y"] + 2) * px), marginSize=px
    )
    texture = np.repeat(image[..., None].astype(np.float32) / 255.0, 3, axis=2)
    uvs = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], dtype=float)  # image top row at y0
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    return _board_quad(spec), faces, uvs, texture


def _board_quad(spec: dict) -> np.ndarray:
    """(4, 3) corners of the board with its one-square margin in the board frame: x right along the image's
    columns, y down along its rows (OpenCV's board coordinates), z = 0."""
    squares_x, squares_y, square = spec["squares_x"], spec["squares_y"], spec["square_length"]
    x0, y0, x1, y1 = -square, -square, (squares_x + 1) * square, (squares_y + 1) * square
    return np.array([[x0, y0, 0], [x1, y0, 0], [x1, y1, 0], [x0, y1, 0]])


def board_poses(
    cameras: list, count: int, rng: np.random.Generator, distance: tuple[float, float] = (0.9, 1.5), field: float = 0.6
) -> list[BoardPose]:
    """`count` poses as a person walking the board around the rig would hold them. Even poses face camera
    k/2 mod n at `distance` metres, centred anywhere within `field` of its half field of view (so that corners reach
    the image's edges, where the distortion shows); odd poses face the point between that camera and the next
    one around the rig from the middle of the volume, so that both see it and the pose graph connects.
    Each is tilted (by up to 40 degrees facing a camera, 12 between two) and jittered sideways."""
    centres = np.array([camera.centre for camera in cameras])
    azimuth = np.arctan2(centres[:, 0], centres[:, 2])
    poses = []
    for k in range(count):
        camera = cameras[(k // 2) % len(cameras)]
        if k % 2 == 0:
            half_field = np.array([camera.width, camera.height]) / 2 / np.diag(camera.K)[:2]  # tangents
            ray = np.append(rng.uniform(-field, field, 2) * half_field, 1.0) @ camera.R
            centre = camera.centre + ray / np.linalg.norm(ray) * rng.uniform(*distance)
            viewer = camera.centre
        else:
            i = (k // 2) % len(cameras)
            # the next camera counter-clockwise (beyond a stereo partner standing beside it), so that consecutive
            # cameras around the rig always share views
            gaps = np.mod(azimuth - azimuth[i], 2 * np.pi)
            gaps[gaps < np.radians(8.0)] = np.inf
            viewer = 0.5 * (centres[i] + centres[int(np.argmin(gaps))])
            horizontal = viewer * [1.0, 0.0, 1.0]
            centre = horizontal / max(np.linalg.norm(horizontal), 1e-9) * 0.6 + [0.0, viewer[1], 0.0]
            centre = centre + camera.R[:2].T @ rng.uniform(-0.1, 0.1, 2)
        centre[1] = np.clip(centre[1], 0.5, 2.0)
        # board axes: x right and y down on the face, z into the board, the face towards the viewer; then tilted
        z_axis = centre - viewer
        z_axis /= np.linalg.norm(z_axis)
        x_axis = np.cross([0.0, -1.0, 0.0], z_axis)
        x_axis /= np.linalg.norm(x_axis)
        facing = np.stack([x_axis, np.cross(z_axis, x_axis), z_axis], axis=1)
        limit = (
            40.0 if k % 2 == 0 else 12.0
        )  # tilts make the focal length observable; views between two cameras are oblique already
        tilt = Rotation.from_euler(
            "xyz", [*rng.uniform(-limit, limit, 2), rng.uniform(-15, 15)], degrees=True
        ).as_matrix()
        poses.append(BoardPose(facing @ tilt, centre))
    return poses


def floor_pose() -> BoardPose:
    """The floor board's pose: lying flat on the studio floor (y = 0), printed face up, its centre at the studio's
    origin, its columns (board x) along the studio's +x and its rows (board y) along +z, so that the board's z axis
    (into the board) points down, -y."""
    rotation = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # columns: board x, y, z in the studio
    return BoardPose(rotation, np.zeros(3))


def board_world_vertices(spec: dict, pose: BoardPose) -> np.ndarray:
    """(4, 3) world corners of the board quad at `pose` (the board's centre at pose.centre)."""
    vertices = _board_quad(spec)  # the corners only: no board image is drawn per pose and camera
    width, height = spec["squares_x"] * spec["square_length"], spec["squares_y"] * spec["square_length"]
    centred = vertices - np.array([width / 2, height / 2, 0.0])
    return centred @ pose.rotation.T + pose.centre


def board_in_view(spec: dict, pose: BoardPose, camera) -> bool:
    """Whether any of the board's printed face can show in the camera's image: turned towards it, in front of it
    and overlapping the image (a cheap test that lets renders skip the views that see only the room)."""
    corners = board_world_vertices(spec, pose)
    if -pose.rotation[:, 2] @ (camera.centre - pose.centre) <= 0:
        return False
    depth = camera.world_to_camera(corners)[:, 2]
    if np.all(depth <= 0):
        return False
    if np.any(depth <= 0):
        return True  # straddles the camera's plane: leave it to the renderer
    pixels = camera.project(corners)
    return bool(np.all(pixels.max(0) >= 0) and np.all(pixels.min(0) < [camera.width, camera.height]))
