"""Known-answer fixtures shared by the test suite and the benchmarks: small synthetic body models, an SMPL-X-shaped
set of random arrays, and a ring of cameras with detections of known points. Importable, so that benchmarks use
the same cases as the tests without reaching into tests/."""

from __future__ import annotations

import numpy as np

from smplxlite.body import smplx as smplx_body
from smplxlite.body.keypoints import KEYPOINT_NAMES, NUM_KEYPOINTS
from smplxlite.body.model import REGION_NAMES, BodyModel
from smplxlite.geometry import intrinsics, look_at

RING_WIDTH, RING_HEIGHT = 400, 300


def random_smplx_arrays(seed: int = 0) -> dict[str, np.ndarray]:
    """Random arrays with the exact keys and shapes of SMPLX_NEUTRAL.npz (v1.1: 300 shape + 100 expression)."""
    rng = np.random.default_rng(seed)
    n, f, k = smplx_body.NUM_VERTICES, smplx_body.NUM_FACES, smplx_body.NUM_JOINTS
    weights = rng.random((n, k)) ** 8  # peaked, like real skinning weights
    j_regressor = rng.random((k, n)) * (rng.random((k, n)) < 0.002)
    j_regressor[:, 0] += 1e-3
    kintree = np.stack([smplx_body.PARENTS, np.arange(k)]).astype(np.uint32)  # parents[0] stored as 2**32 - 1
    return {
        "v_template": rng.normal(scale=0.3, size=(n, 3)).astype(np.float32),
        "f": rng.integers(0, n, size=(f, 3)).astype(np.uint32),
        "shapedirs": rng.normal(scale=1e-3, size=(n, 3, 400)).astype(np.float32),
        "posedirs": rng.normal(scale=1e-3, size=(n, 3, 486)).astype(np.float32),
        "J_regressor": (j_regressor / j_regressor.sum(axis=1, keepdims=True)).astype(np.float32),
        "kintree_table": kintree,
        "weights": (weights / weights.sum(axis=1, keepdims=True)).astype(np.float32),
        "vt": rng.random((11313, 2)).astype(np.float32),
        "ft": rng.integers(0, 11313, size=(f, 3)).astype(np.uint32),
        "lmk_faces_idx": rng.integers(0, f, size=51).astype(np.uint32),
        "lmk_bary_coords": rng.dirichlet(np.ones(3), size=51).astype(np.float32),
        "hands_componentsl": rng.normal(size=(45, 45)).astype(np.float32),
        "hands_componentsr": rng.normal(size=(45, 45)).astype(np.float32),
        "hands_meanl": rng.normal(scale=0.1, size=45).astype(np.float32),
        "hands_meanr": rng.normal(scale=0.1, size=45).astype(np.float32),
        "dynamic_lmk_faces_idx": rng.integers(0, f, size=(79, 17)).astype(np.uint32),
        "dynamic_lmk_bary_coords": rng.dirichlet(np.ones(3), size=(79, 17)).astype(np.float32),
    }


def chain_body_model(
    num_joints: int = 4, vertices_per_bone: int = 30, seed: int = 0, pose_correctives: bool = True
) -> BodyModel:
    """A small body model: a chain of bones along y with random vertices around it, random blend shapes."""
    rng = np.random.default_rng(seed)
    n = num_joints * vertices_per_bone
    bone = np.repeat(np.arange(num_joints), vertices_per_bone)
    vertices = np.stack(
        [rng.normal(scale=0.05, size=n), bone * 0.2 + rng.random(n) * 0.2, rng.normal(scale=0.05, size=n)], 1
    )
    weights = np.eye(num_joints)[bone] * 0.7 + rng.random((n, num_joints)) * 0.3 / num_joints
    weights /= weights.sum(axis=1, keepdims=True)
    j_regressor = np.zeros((num_joints, n))
    for joint in range(num_joints):
        j_regressor[joint, bone == joint] = 1.0 / vertices_per_bone
    faces = rng.integers(0, n, size=(2 * n, 3))
    return BodyModel(
        v_template=vertices,
        f=faces,
        shapedirs=rng.normal(scale=0.01, size=(n, 3, 5)),
        exprdirs=rng.normal(scale=0.01, size=(n, 3, 3)),
        posedirs=rng.normal(scale=0.01, size=(9 * (num_joints - 1), 3 * n))
        if pose_correctives
        else np.zeros((0, 3 * n)),
        J_regressor=j_regressor,
        parents=np.arange(num_joints) - 1,
        weights=weights,
        vt=rng.random((n, 2)),
        ft=faces.copy(),
        keypoint_regressor=rng.dirichlet(np.ones(n + num_joints), size=NUM_KEYPOINTS),
        joint_names=np.array([f"joint{k}" for k in range(num_joints)]),
        keypoint_names=np.array(KEYPOINT_NAMES),
        regions=np.zeros(n, dtype=np.int32),
        region_names=np.array(REGION_NAMES),
        meta={"source": "test chain"},
    )


def camera_ring(count: int, seed: int = 0, distortion=(0.02, -0.01, 0.0, 0.0, 0.0)):
    """`count` cameras on a 2.5 m circle around a standing person, looking at the hips, with mild distortion."""
    rng = np.random.default_rng(seed)
    K = intrinsics(RING_WIDTH, RING_HEIGHT, 60.0)
    return [
        look_at(
            [2.5 * np.sin(a), 1.2 + 0.2 * rng.normal(), 2.5 * np.cos(a)],
            [0.0, 1.0, 0.0],
            K,
            RING_WIDTH,
            RING_HEIGHT,
            dist=distortion,
        )
        for a in np.linspace(0, 2 * np.pi, count, endpoint=False)
    ]


def observe_points(cameras, truth, noise=1.0, outliers=0.0, dropout=0.0, seed=1):
    """Detections (F, C, J, 3) of points truth (F, J, 3) in cameras of a `camera_ring`, where they land in the image:
    pixel noise (px), a fraction of gross outliers anywhere in the image and of drop-outs; returns the detections and
    the (F, C, J) mask of views that are true inliers."""
    rng = np.random.default_rng(seed)
    frames, joints = truth.shape[:2]
    detections = np.zeros((frames, len(cameras), joints, 3))
    good = np.ones((frames, len(cameras), joints), dtype=bool)
    for index, camera in enumerate(cameras):
        pixels = camera.project(truth.reshape(-1, 3)).reshape(frames, joints, 2)
        detections[:, index, :, :2] = pixels + rng.normal(0, noise, pixels.shape)
        detections[:, index, :, 2] = rng.uniform(0.5, 1.0, (frames, joints))
        outside = (pixels < 0).any(-1) | (pixels[..., 0] >= RING_WIDTH) | (pixels[..., 1] >= RING_HEIGHT)
        detections[:, index][outside] = 0.0
        good[:, index] &= ~outside
        wrong = rng.random((frames, joints)) < outliers
        detections[:, index][wrong, :2] = rng.uniform([0, 0], [RING_WIDTH, RING_HEIGHT], (wrong.sum(), 2))
        good[:, index] &= ~wrong
    dropped = rng.random(good.shape) < dropout
    detections[dropped] = 0.0
    return detections, good & ~dropped
