"""Shared fixtures: small synthetic body models and an SMPL-X-shaped file of random arrays."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from smplxlite.testing import chain_body_model, random_smplx_arrays

TINY_FIT_FRAMES = [0, 1, 2]


@pytest.fixture(scope="session")
def smplx_file(tmp_path_factory):
    """Path of an SMPLX_NEUTRAL.npz look-alike filled with random arrays."""
    path = tmp_path_factory.mktemp("smplx") / "SMPLX_NEUTRAL.npz"
    np.savez(path, **random_smplx_arrays())
    return path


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
    from smplxlite.body_fit.fit import BodyFitSettings, fit_action
    from smplxlite.synthetic import SyntheticSettings, generate_capture
    from smplxlite.triangulation import TriangulationSettings, triangulate_chunk

    root = tmp_path_factory.mktemp("fit") / "s01" / "greeting"
    generate_capture(
        SyntheticSettings.from_config({"preset": "tiny"}, seed=4),
        anny_model_file,
        "s01",
        "greeting",
        TINY_FIT_FRAMES,
        root,
    )
    cameras_path = root / "gt" / "cameras.json"
    keypoints3d_dir = root.parent / "keypoints3d"
    triangulate_chunk(
        root / "annots", cameras_path, TINY_FIT_FRAMES, TriangulationSettings(min_inliers=2), keypoints3d_dir
    )
    out = root.parent / "body_fit"
    fit = fit_action(
        [keypoints3d_dir], [root / "annots"], cameras_path, anny_model_file, TINY_FIT_FRAMES, BodyFitSettings(), out
    )
    return root, keypoints3d_dir, out, fit


@pytest.fixture(scope="session")
def anny_lite_file(anny_model_file, tmp_path_factory):
    """The Lite transfer of the open default model (default settings) and its report, made once per session."""
    from smplxlite.body.lite import LiteSettings, lite_model_to_file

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


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """The tiny configuration run end to end by a local Snakemake in a temporary copy of the workflow, once per test
    session: its working directory. Tests that change it work on a copy. SMPLXLITE_TINY_RUN names the working
    directory of a finished tiny run to take instead, for a developer rerunning the tests that use it."""
    from tests.workflow_runs import copy_workflow, snakemake

    if os.environ.get("SMPLXLITE_TINY_RUN"):
        return Path(os.environ["SMPLXLITE_TINY_RUN"])
    workdir = copy_workflow(tmp_path_factory.mktemp("tiny_run"))
    snakemake(workdir, "--configfile=config/tiny/config.yaml", timeout=1800)
    return workdir
