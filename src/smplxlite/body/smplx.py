"""Converter from the user's own SMPL-X file (`SMPLX_NEUTRAL.npz` and kin) to the body model file.

The SMPL-X licence forbids redistribution, so nothing of it ships: the user points the config at their download.
Version 1.1 files hold 300 shape and 100 expression components in `shapedirs` (N, 3, 400); version 1.0 holds 10 + 10.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from smplxlite.body.keypoints import FACE51, FINGERS, KEYPOINT_NAMES, KeypointSources
from smplxlite.body.model import REGION_NAMES, BodyModel, BodyModelError
from smplxlite.body.regions import hidden_vertices, read_region_file

NUM_VERTICES, NUM_FACES, NUM_JOINTS = 10475, 20908, 55
PARENTS = np.array(
    [
        -1,
        0,
        0,
        0,
        1,
        2,
        3,
        4,
        5,
        6,
        7,
        8,
        9,
        9,
        9,
        12,
        13,
        14,
        16,
        17,
        18,
        19,
        15,
        15,
        15,
        20,
        25,
        26,
        20,
        28,
        29,
        20,
        31,
        32,
        20,
        34,
        35,
        20,
        37,
        38,
        21,
        40,
        41,
        21,
        43,
        44,
        21,
        46,
        47,
        21,
        49,
        50,
        21,
        52,
        53,
    ]
)
_HAND_JOINTS = tuple(f"{finger}{k}" for finger in ("index", "middle", "pinky", "ring", "thumb") for k in (1, 2, 3))
JOINT_NAMES = (
    (
        "pelvis",
        "left_hip",
        "right_hip",
        "spine1",
        "left_knee",
        "right_knee",
        "spine2",
        "left_ankle",
        "right_ankle",
        "spine3",
        "left_foot",
        "right_foot",
        "neck",
        "left_collar",
        "right_collar",
        "head",
        "left_shoulder",
        "right_shoulder",
        "left_elbow",
        "right_elbow",
        "left_wrist",
        "right_wrist",
        "jaw",
        "left_eye_smplhf",
        "right_eye_smplhf",
    )
    + tuple(f"left_{name}" for name in _HAND_JOINTS)
    + tuple(f"right_{name}" for name in _HAND_JOINTS)
)
# Surface points of body25 and the fingertips on the SMPL-X mesh (vertex ids as in the smplx package and EasyMocap).
_BODY_VERTICES = {
    "nose": 9120,
    "right_eye": 9929,
    "left_eye": 9448,
    "right_ear": 616,
    "left_ear": 6,
    "left_big_toe": 5770,
    "left_small_toe": 5780,
    "left_heel": 8846,
    "right_big_toe": 8463,
    "right_small_toe": 8474,
    "right_heel": 8635,
}
_BODY_JOINTS = {
    "neck": 12,
    "right_shoulder": 17,
    "right_elbow": 19,
    "right_wrist": 21,
    "left_shoulder": 16,
    "left_elbow": 18,
    "left_wrist": 20,
    "mid_hip": 0,
    "right_hip": 2,
    "right_knee": 5,
    "right_ankle": 8,
    "left_hip": 1,
    "left_knee": 4,
    "left_ankle": 7,
}
_FINGERTIPS = {
    "left": {"thumb": 5361, "index": 4933, "middle": 5058, "ring": 5169, "pinky": 5286},
    "right": {"thumb": 8079, "index": 7669, "middle": 7794, "ring": 7905, "pinky": 8022},
}
REQUIRED_KEYS = (
    "v_template",
    "f",
    "shapedirs",
    "posedirs",
    "J_regressor",
    "kintree_table",
    "weights",
    "vt",
    "ft",
    "lmk_faces_idx",
    "lmk_bary_coords",
)


def convert_smplx(
    path: str | os.PathLike,
    regions_path: str | os.PathLike | None = None,
    num_expression: int | None = None,
    hidden_directions: int = 128,
) -> BodyModel:
    """Read an SMPL-X `.npz` and return it as a body model file with keypoint regressor and regions.

    num_expression: how many of the last `shapedirs` components are expressions (None: 100 for 400 components,
    10 for 20); regions_path: JSON {region: [vertex ids]} (None: label the vertices hidden from every direction
    as 'hidden', found by ray casting over `hidden_directions` directions).
    """
    path = Path(path)
    if not path.is_file():
        raise BodyModelError(f"{path}: SMPL-X file not found (set body_model.smplx.path in the config)")
    with np.load(path, allow_pickle=False) as data:
        missing = [key for key in REQUIRED_KEYS if key not in data.files]
        if missing:
            raise BodyModelError(f"{path}: not an SMPL-X model file, missing {', '.join(missing)}")
        arrays = {key: np.asarray(data[key]) for key in REQUIRED_KEYS}
    expected = {
        "v_template": (NUM_VERTICES, 3),
        "f": (NUM_FACES, 3),
        "weights": (NUM_VERTICES, NUM_JOINTS),
        "J_regressor": (NUM_JOINTS, NUM_VERTICES),
        "posedirs": (NUM_VERTICES, 3, 9 * (NUM_JOINTS - 1)),
    }
    for key, shape in expected.items():
        if arrays[key].shape != shape:
            raise BodyModelError(f"{path}: {key} has shape {arrays[key].shape}, SMPL-X has {shape}")
    parents = arrays["kintree_table"][0].astype(np.int64)
    parents[0] = -1  # stored as the unsigned maximum in some releases
    if not np.array_equal(parents, PARENTS):
        raise BodyModelError(f"{path}: kintree_table is not SMPL-X's joint tree")
    components = arrays["shapedirs"].shape[2]
    if num_expression is None:
        num_expression = {400: 100, 20: 10}.get(components)
        if num_expression is None:
            raise BodyModelError(f"{path}: {components} shape components; set body_model.smplx.num_expression")
    if not 0 <= num_expression < components:
        raise BodyModelError(f"{path}: num_expression {num_expression} must be below the {components} components")
    vertices, faces = arrays["v_template"].astype(np.float64), arrays["f"].astype(np.int64)
    if regions_path is not None:
        regions, region_names = read_region_file(regions_path, NUM_VERTICES)
    else:
        region_names = np.array(REGION_NAMES)
        regions = np.where(hidden_vertices(vertices, faces, hidden_directions), REGION_NAMES.index("hidden"), 0)
    return BodyModel(
        v_template=vertices,
        f=faces,
        shapedirs=arrays["shapedirs"][:, :, : components - num_expression],
        exprdirs=arrays["shapedirs"][:, :, components - num_expression :],
        posedirs=arrays["posedirs"].reshape(-1, arrays["posedirs"].shape[2]).T,
        J_regressor=arrays["J_regressor"],
        parents=parents,
        weights=arrays["weights"],
        vt=arrays["vt"],
        ft=arrays["ft"].astype(np.int64),
        keypoint_regressor=smplx_keypoint_regressor(faces, arrays["lmk_faces_idx"], arrays["lmk_bary_coords"]),
        joint_names=np.array(JOINT_NAMES),
        keypoint_names=np.array(KEYPOINT_NAMES),
        regions=regions.astype(np.int32),
        region_names=region_names,
        meta={
            "source": "SMPL-X",
            "file": path.name,
            "licence": "SMPL-X model licence (not redistributable)",
            "num_shape": components - num_expression,
            "num_expression": num_expression,
            "regions": "user file" if regions_path else f"hidden from {hidden_directions} directions",
        },
    )


def smplx_keypoint_regressor(
    faces: np.ndarray, landmark_faces: np.ndarray, landmark_barycentrics: np.ndarray
) -> np.ndarray:
    """(118, N + K) regressor: body25 from SMPL-X joints and surface vertices, hands from finger joints and
    fingertip vertices, the 51 face points from SMPL-X's static landmarks (face ids and barycentrics)."""
    sources = KeypointSources(NUM_VERTICES, NUM_JOINTS)
    for name, joint in _BODY_JOINTS.items():
        sources.joint(name, joint)
    for name, vertex in _BODY_VERTICES.items():
        sources.vertex(name, vertex)
    for side in ("left", "right"):
        sources.joint(f"{side}_hand_wrist", JOINT_NAMES.index(f"{side}_wrist"))
        for finger in FINGERS:
            for k in (1, 2, 3):
                sources.joint(f"{side}_hand_{finger}_{k}", JOINT_NAMES.index(f"{side}_{finger}{k}"))
            sources.vertex(f"{side}_hand_{finger}_4", _FINGERTIPS[side][finger])
    if landmark_faces.shape != (51,) or landmark_barycentrics.shape != (51, 3):
        raise BodyModelError(
            f"SMPL-X landmarks: expected 51 faces and (51, 3) barycentrics, got {landmark_faces.shape}"
        )
    for name, face, weights in zip(FACE51, landmark_faces, landmark_barycentrics):
        sources.vertices(f"face_{name}", faces[int(face)], weights)
    return sources.matrix()
