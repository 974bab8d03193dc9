"""Helpers of the workflow tests: a temporary copy of the workflow and Snakemake through its command line."""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from smplxlite.io import read_exr_channels, read_mesh

REPO = Path(__file__).resolve().parents[1]
WORKFLOW_FILES = ("Snakefile", "workflow", "config", "envs", "profiles")


def copy_workflow(destination: Path) -> Path:
    """Copy the files a run needs (no results, no generated resources) into `destination`."""
    destination.mkdir(parents=True, exist_ok=True)
    for name in WORKFLOW_FILES:
        source = REPO / name
        (shutil.copytree if source.is_dir() else shutil.copy)(source, destination / name)
    return destination


@functools.cache
def start_test_slurm() -> None:
    """Snakemake's SLURM executor plugin runs `scontrol show config` each time Snakemake starts, and where a SLURM
    client is installed but no controller answers, that waits about 10 s. Where a client is installed, start the
    tests' single-node SLURM once (.ci/slurm.sh, the SLURM test's; it leaves a running one as it is), so that a start
    takes a second. Where it cannot start (not root), the runs only start slower."""
    if shutil.which("sacct") is not None:
        subprocess.run(["bash", str(REPO / ".ci" / "slurm.sh")], capture_output=True, timeout=600)


def snakemake(workdir: Path, *args: str, check: bool = True, timeout: int = 600) -> subprocess.CompletedProcess:
    """Run `snakemake --cores 1 *args` in `workdir`; with `check`, fail with its output when it fails."""
    start_test_slurm()
    result = subprocess.run(
        [sys.executable, "-m", "snakemake", "--cores", "1", *args],
        cwd=workdir,
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    if check and result.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed:\n{result.stdout}\n{result.stderr}")
    return result


def temporary_files(results: Path) -> list[Path]:
    """Files and folders under results/ with hidden names: the atomic writers' temporaries
    (smplxlite.io.atomic.partial_name), Snakemake's own timestamps left out."""
    return [path for path in results.rglob(".*") if path.name != ".snakemake_timestamp"]


# float arrays of two runs of a stage differ in their last bits where the stage sums in threads (Lite-D: 5e-13 m),
# which can move the 7th digit that OBJ files keep
FLOAT_TOLERANCE = {"rtol": 2e-6, "atol": 1e-9}
TIME_COLUMNS = r"seconds|_s$"


def assert_same_output(expected: Path, actual: Path) -> None:
    """The same files (a folder: the same names), each equal: arrays (npy, npz, EXR pixels, meshes) equal, floats
    within FLOAT_TOLERANCE; tables equal but for their time columns; other files byte for byte."""
    if expected.is_dir():
        names = lambda folder: sorted(  # noqa: E731
            str(path.relative_to(folder)) for path in folder.rglob("*") if path.name != ".snakemake_timestamp"
        )
        assert names(actual) == names(expected), actual
        for name in names(expected):
            if (expected / name).is_file():
                assert_same_output(expected / name, actual / name)
        return
    if expected.suffix == ".npz":
        with np.load(expected) as want, np.load(actual) as got:
            assert sorted(want.files) == sorted(got.files), actual
            for key in want.files:
                _assert_same_array(got[key], want[key], f"{actual}: {key}")
    elif expected.suffix == ".npy":
        _assert_same_array(np.load(actual), np.load(expected), str(actual))
    elif expected.suffix == ".exr":
        want, got = read_exr_channels(expected), read_exr_channels(actual)
        assert list(got) == list(want), actual
        for name in want:
            _assert_same_array(got[name], want[name], f"{actual}: {name}")
    elif expected.suffix in (".obj", ".ply"):
        want, got = read_mesh(expected), read_mesh(actual)
        for key in ("vertices", "faces", "uvs", "uv_faces", "texture"):
            if getattr(want, key) is None:
                assert getattr(got, key) is None, f"{actual}: {key}"
            else:
                _assert_same_array(getattr(got, key), getattr(want, key), f"{actual}: {key}")
    elif expected.suffix == ".tsv":
        want, got = (pd.read_csv(path, sep="\t") for path in (expected, actual))
        times = want.columns[want.columns.str.contains(TIME_COLUMNS)]
        pd.testing.assert_frame_equal(got.drop(columns=times), want.drop(columns=times), obj=str(actual))
    else:
        assert actual.read_bytes() == expected.read_bytes(), actual


def _assert_same_array(got: np.ndarray, want: np.ndarray, where: str) -> None:
    assert got.dtype == want.dtype and got.shape == want.shape, where
    if want.dtype.kind == "f":
        np.testing.assert_allclose(got, want, **FLOAT_TOLERANCE, err_msg=where)
    else:
        np.testing.assert_array_equal(got, want, err_msg=where)
