"""The keypoint order every stage uses (docs/architecture.md): OpenPose body25, left hand 21, right hand 21, face 51
(OpenPose's 70 face points less the 17 contour points and the 2 pupils), 118 in all, as EasyMocap's bodyhandface.

A body model maps its posed vertices and joints to these keypoints with `keypoint_regressor` (M, N + K); rows are
built from three kinds of sources with `KeypointSources`: a joint, a vertex, or barycentric weights on a face.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

BODY25 = (
    "nose",
    "neck",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "mid_hip",
    "right_hip",
    "right_knee",
    "right_ankle",
    "left_hip",
    "left_knee",
    "left_ankle",
    "right_eye",
    "left_eye",
    "right_ear",
    "left_ear",
    "left_big_toe",
    "left_small_toe",
    "left_heel",
    "right_big_toe",
    "right_small_toe",
    "right_heel",
)
FINGERS = ("thumb", "index", "middle", "ring", "pinky")
# OpenPose hand order: wrist, then per finger from the palm outwards: thumb CMC, MCP, IP, tip; other fingers MCP,
# PIP, DIP, tip.
HAND21 = ("wrist",) + tuple(f"{finger}_{k}" for finger in FINGERS for k in (1, 2, 3, 4))
FACE51 = (
    tuple(f"right_eyebrow_{k}" for k in range(5))
    + tuple(f"left_eyebrow_{k}" for k in range(5))
    + tuple(f"nose_bridge_{k}" for k in range(4))
    + tuple(f"nose_bottom_{k}" for k in range(5))
    + tuple(f"right_eye_{k}" for k in range(6))
    + tuple(f"left_eye_{k}" for k in range(6))
    + tuple(f"outer_lip_{k}" for k in range(12))
    + tuple(f"inner_lip_{k}" for k in range(8))
)
KEYPOINT_NAMES = (
    BODY25
    + tuple(f"left_hand_{name}" for name in HAND21)
    + tuple(f"right_hand_{name}" for name in HAND21)
    + tuple(f"face_{name}" for name in FACE51)
)
NUM_KEYPOINTS = len(KEYPOINT_NAMES)
BODY = slice(0, 25)
LEFT_HAND = slice(25, 46)
RIGHT_HAND = slice(46, 67)
FACE = slice(67, 118)
# Index of each keypoint's mirror image (left <-> right), for flip augmentation and swap detection.
_MIRROR_FACE = (
    list(range(9, 4, -1))
    + list(range(4, -1, -1))
    + list(range(10, 14))
    + list(range(18, 13, -1))
    + [28, 27, 26, 25, 30, 29]
    + [22, 21, 20, 19, 24, 23]
    + [37, 36, 35, 34, 33, 32, 31, 42, 41, 40, 39, 38]
    + [47, 46, 45, 44, 43, 50, 49, 48]
)


def mirror_index() -> np.ndarray:
    """(118,) index of the left/right mirror of each keypoint (the face following OpenPose's numbering)."""
    names = list(KEYPOINT_NAMES)
    swapped = [
        name.replace("left", "@").replace("right", "left").replace("@", "right")
        if not name.startswith("face_")
        else name
        for name in names
    ]
    index = np.array([names.index(name) for name in swapped])
    index[FACE] = FACE.start + np.array(_MIRROR_FACE)
    return index


@dataclass
class KeypointSources:
    """Builds a keypoint regressor row by row. num_vertices, num_joints: the body model's N and K."""

    num_vertices: int
    num_joints: int
    rows: dict[int, dict[int, float]] = field(default_factory=dict)

    def joint(self, keypoint: str, joint: int) -> None:
        self._set(keypoint, {self.num_vertices + joint: 1.0})

    def vertex(self, keypoint: str, vertex: int) -> None:
        self._set(keypoint, {vertex: 1.0})

    def vertices(self, keypoint: str, vertices, weights=None) -> None:
        """A weighted mean of vertices (uniform when weights is None)."""
        vertices = np.asarray(vertices).reshape(-1)
        weights = (
            np.full(len(vertices), 1.0 / len(vertices))
            if weights is None
            else np.asarray(weights, float) / np.sum(weights)
        )
        entries: dict[int, float] = {}
        for vertex, weight in zip(vertices, weights):
            entries[int(vertex)] = entries.get(int(vertex), 0.0) + float(weight)
        self._set(keypoint, entries)

    def blend(self, keypoint: str, sources: list[tuple[str, int, float]]) -> None:
        """A weighted sum of ('joint' | 'vertex', id, weight) terms; weights should sum to 1."""
        entries: dict[int, float] = {}
        for kind, index, weight in sources:
            column = self.num_vertices + index if kind == "joint" else index
            entries[column] = entries.get(column, 0.0) + weight
        self._set(keypoint, entries)

    def matrix(self) -> np.ndarray:
        """(118, N + K) regressor; raises ValueError naming any keypoint without a source."""
        missing = [KEYPOINT_NAMES[k] for k in range(NUM_KEYPOINTS) if k not in self.rows]
        if missing:
            raise ValueError(f"keypoints without a source: {', '.join(missing)}")
        regressor = np.zeros((NUM_KEYPOINTS, self.num_vertices + self.num_joints))
        for row, entries in self.rows.items():
            regressor[row, list(entries)] = list(entries.values())
        return regressor

    def _set(self, keypoint: str, entries: dict[int, float]) -> None:
        if keypoint not in KEYPOINT_NAMES:
            raise ValueError(f"unknown keypoint '{keypoint}'")
        self.rows[KEYPOINT_NAMES.index(keypoint)] = entries
