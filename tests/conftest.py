"""Shared fixtures: small synthetic body models, an SMPL-X-shaped file of random arrays, the tiny calibration
session, the tiny end-to-end run and the body models it converts; and the order and grouping of the tests for
pytest-xdist (`make test` runs one test process per core): the files that several modules use are made once per
session and shared by the processes (the converted body models by the tiny run itself),
a module's tests stay in one process (its module fixtures are made once), and the tiny run is made in the background
from the start while the tests that need it wait at the end."""

from __future__ import annotations

import fcntl
import inspect
import os
from pathlib import Path

# one thread per test process under pytest-xdist: the OpenMP threads of torch and of the BLAS wait by spinning, and
# two processes of two spinning threads on 2 cores took the suite from 1050 to 1550 s of CPU
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402

from smplxlite.testing import chain_body_model, random_smplx_arrays

TINY_FIT_FRAMES = [0, 1, 2]
REPO = Path(__file__).resolve().parents[1]


def tiny_config() -> dict:
    """config/tiny/config.yaml, the tiny run's configuration."""
    return yaml.safe_load((REPO / "config" / "tiny" / "config.yaml").read_text())


def shared_root(tmp_path_factory) -> Path:
    """The folder of this session's shared outputs: the one that pytest-xdist's processes have in common."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def shared_output(tmp_path_factory, name: str, make) -> Path:
    """The file or folder `name` made by `make(path)` once per test session, by the first test process that asks;
    the others wait for it under a lock."""
    path = shared_root(tmp_path_factory) / "shared" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    done = path.with_name(path.name + ".done")
    with open(path.with_name(path.name + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            make(path)
            done.touch()
    return path


@pytest.fixture(scope="session")
def smplx_file(tmp_path_factory):
    """Path of an SMPLX_NEUTRAL.npz look-alike filled with random arrays."""
    return shared_output(
        tmp_path_factory, "smplx/SMPLX_NEUTRAL.npz", lambda path: np.savez(path, **random_smplx_arrays())
    )


@pytest.fixture
def chain_model():
    return chain_body_model()


@pytest.fixture(scope="session")
def anny_model_file(tiny_run_inputs):
    """The open default body model with the default conversion settings and seed (config/tiny sets none), as the
    tiny run's body_model_anny job converted it; its report is conversion.json beside it. One conversion serves every
    test (it takes 0.5 to 2.2 min on 2 cores; each test module converted its own before)."""
    return tiny_run_inputs / "resources" / "body_models" / "anny" / "model.npz"


@pytest.fixture(scope="session")
def tiny_fit(anny_model_file, tmp_path_factory):
    """The tiny capture of one action: its simulated detections triangulated with the true cameras (handed to the
    stage as a calibration file, as an import would), then fitted. The tiny rig has 4 RGB cameras on a 120 degree
    arc, so a keypoint is often seen by 2 views only: it triangulates with min_inliers 2, and the capture has the
    detector of config/tiny (the easy one), as the tiny run does."""
    from smplxlite.body_fit.fit import BodyFitSettings, fit_action
    from smplxlite.synthetic import SyntheticSettings, generate_capture
    from smplxlite.triangulation import TriangulationSettings, triangulate_chunk

    root = tmp_path_factory.mktemp("fit") / "s01" / "greeting"
    generate_capture(
        SyntheticSettings.from_config(tiny_config()["synthetic"], seed=4),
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
def anny_lite_file(tiny_run_inputs):
    """The Lite transfer of the open default model with the default settings (config/tiny sets none), as the tiny
    run's lite job made it; its report is lite.json beside it."""
    return tiny_run_inputs / "resources" / "body_models" / "anny_lite" / "model.npz"


@pytest.fixture(scope="session")
def tiny_calibration(tmp_path_factory):
    """A ChArUco calibration session of the tiny synthetic rig, generated once per test session."""
    from smplxlite.synthetic import SyntheticSettings, generate_calibration

    settings = SyntheticSettings.from_config({"preset": "tiny"}, seed=5)
    return shared_output(tmp_path_factory, "tiny/calibration", lambda path: generate_calibration(settings, path))


@pytest.fixture(scope="session")
def tiny_run(tiny_run_builder):
    """The tiny configuration run end to end by a local Snakemake in a temporary copy of the workflow, with every
    gt/ folder out of reach while the stages ran (tests.workflow_runs.build_tiny_run), once per test session: its
    working directory. Tests that change it work on a copy. SMPLXLITE_TINY_RUN names the working directory of a
    finished tiny run to take instead, for a developer rerunning the tests."""
    return tiny_run_builder.result()


@pytest.fixture(scope="session")
def tiny_run_inputs(tiny_run_builder):
    """The tiny run's working directory as soon as its generated inputs are complete (resources/: the body models,
    the captures without their gt/ and the calibration session), before its stages have run."""
    return tiny_run_builder.inputs()


def _uses(item, fixture: str) -> bool:
    return fixture in getattr(item, "fixturenames", ())


def _asks_for(item, fixture: str) -> bool:
    """Whether the test function itself takes `fixture` (not only through another fixture)."""
    function = getattr(item, "function", None)
    return function is not None and fixture in inspect.signature(function).parameters


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Order: the tests that start from the tiny run's inputs themselves first (the SLURM run, the longest), then
    the tests that need none of the tiny run, then those that need its generated inputs (the body models), then the
    tests on the finished tiny run, so that each waits for the run as little as possible. A module's tests that do
    not use the finished run stay in one test process (xdist_group), so that its module fixtures are made once."""
    early = [item for item in items if _asks_for(item, "tiny_run_inputs")]
    late = [item for item in items if _uses(item, "tiny_run") and item not in early]
    middle = [item for item in items if item not in early and item not in late]
    for item in middle:
        item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    middle.sort(key=lambda item: _uses(item, "tiny_run_inputs"))  # stable: the collection order within each part
    items[:] = early + middle + late


@pytest.fixture(scope="session", autouse=True)
def tiny_run_builder(request, tmp_path_factory):
    """Starts the tiny run in a background thread at the session's first test where a selected test needs it. With
    pytest-xdist the first process builds it in the folder that the processes share and the others wait for it."""
    from tests.workflow_runs import TinyRunBuilder

    worker = os.environ.get("PYTEST_XDIST_WORKER")
    items = request.session.items
    needed = any(_uses(item, "tiny_run") or _uses(item, "tiny_run_inputs") for item in items)
    given = os.environ.get("SMPLXLITE_TINY_RUN")
    builder = TinyRunBuilder(Path(given) if given else shared_root(tmp_path_factory) / "tiny_run", made=bool(given))
    if needed and worker in (None, "gw0") and not given:
        # the SLURM test waits for the finished run too (tiny_run_builder.result())
        builder.start(stages=any(_uses(item, "tiny_run") or _asks_for(item, "tiny_run_inputs") for item in items))
    yield builder
    builder.join()  # the builder's process stays until the run is made, for the processes that wait for it
