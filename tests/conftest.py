"""Shared fixtures: small synthetic body models and an SMPL-X-shaped file of random arrays."""

from __future__ import annotations

import numpy as np
import pytest

from smplxlite.body import smplx as smplx_body
from smplxlite.body.keypoints import KEYPOINT_NAMES, NUM_KEYPOINTS
from smplxlite.body.model import REGION_NAMES, BodyModel

TINY_FIT_FRAMES = [0, 1, 2]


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


@pytest.fixture(scope="session")
def smplx_file(tmp_path_factory):
    """Path of an SMPLX_NEUTRAL.npz look-alike filled with random arrays."""
    path = tmp_path_factory.mktemp("smplx") / "SMPLX_NEUTRAL.npz"
    np.savez(path, **random_smplx_arrays())
    return path


def chain_body_model(num_joints: int = 4, vertices_per_bone: int = 30, seed: int = 0, pose_correctives: bool = True) -> BodyModel:
    """A small body model: a chain of bones along y with random vertices around it, random blend shapes."""
    rng = np.random.default_rng(seed)
    n = num_joints * vertices_per_bone
    bone = np.repeat(np.arange(num_joints), vertices_per_bone)
    vertices = np.stack([rng.normal(scale=0.05, size=n), bone * 0.2 + rng.random(n) * 0.2, rng.normal(scale=0.05, size=n)], 1)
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
        posedirs=rng.normal(scale=0.01, size=(9 * (num_joints - 1), 3 * n)) if pose_correctives else np.zeros((0, 3 * n)),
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


@pytest.fixture
def chain_model():
    return chain_body_model()


@pytest.fixture(scope="session")
def anny_model_file(tmp_path_factory):
    """The open default body model, converted once per test session with the default settings."""
    from smplxlite.body.anny import AnnyConversionSettings, convert_anny
    from smplxlite.body.model import save_body_model

    path = tmp_path_factory.mktemp("anny") / "model.npz"
    body, _ = convert_anny(AnnyConversionSettings())
    save_body_model(path, body)
    return path


@pytest.fixture(scope="session")
def tiny_fit(anny_model_file, tmp_path_factory):
    """The tiny capture of one action: its simulated detections triangulated with the true cameras (handed to the
    stage as a calibration file, as an import would), then fitted. The tiny rig has 4 RGB cameras on a 120 degree
    arc, so a keypoint is often seen by 2 views only: it triangulates with min_inliers 2, as config/tiny does."""
    from smplxlite.fit.body_fit import FitSettings, fit_action
    from smplxlite.keypoints.triangulation import TriangulationSettings, triangulate_chunk
    from smplxlite.synthetic import SyntheticSettings, generate_capture

    root = tmp_path_factory.mktemp("fit") / "s01" / "greeting"
    generate_capture(SyntheticSettings.from_config({"preset": "tiny"}, seed=4), anny_model_file, "s01", "greeting", TINY_FIT_FRAMES, root)
    cameras_path = root / "gt" / "cameras.json"
    keypoints3d_dir = root.parent / "keypoints3d"
    triangulate_chunk(root / "annots", cameras_path, TINY_FIT_FRAMES, TriangulationSettings(min_inliers=2), keypoints3d_dir)
    out = root.parent / "body_fit"
    fit = fit_action([keypoints3d_dir], [root / "annots"], cameras_path, anny_model_file, TINY_FIT_FRAMES, FitSettings(), out)
    return root, keypoints3d_dir, out, fit


@pytest.fixture(scope="session")
def anny_lite_file(anny_model_file, tmp_path_factory):
    """The Lite transfer of the open default model (default settings) and its report, made once per session."""
    from smplxlite.fit.lite import LiteSettings, lite_model_to_file

    out = tmp_path_factory.mktemp("lite")
    lite_model_to_file(anny_model_file, LiteSettings(), out / "model.npz", out / "lite.json")
    return out / "model.npz"


@pytest.fixture(scope="session")
def tiny_calibration(tmp_path_factory):
    """A ChArUco calibration session of the tiny synthetic rig, generated once per test session."""
    from smplxlite.synthetic import SyntheticSettings, generate_calibration

    root = tmp_path_factory.mktemp("tiny") / "calibration"
    generate_calibration(SyntheticSettings.from_config({"preset": "tiny"}, seed=5), root)
    return root
