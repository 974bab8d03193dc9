"""Helpers of the workflow tests: a temporary copy of the workflow and Snakemake through its command line."""

from __future__ import annotations

import fcntl
import functools
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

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


TINY_CONFIG = "--configfile=config/tiny/config.yaml"


def build_tiny_run(workdir: Path, inputs_made=lambda: None, stages: bool = True) -> None:
    """Run the tiny configuration end to end in `workdir` with the truth out of reach: the generated inputs (the
    body models, the synthetic captures and the calibration session) are made first, then every gt/ folder is moved
    out of the working directory while the stages run, and put back after, so that a stage that reads the truth
    fails the run. `inputs_made()` is called when resources/ is complete, before the stages run;
    without `stages`, the run stops there."""
    copy_workflow(workdir)
    until = ("synthetic_capture", "synthetic_calibration", "lite")
    snakemake(workdir, TINY_CONFIG, "--until", *until, timeout=1800)
    if not stages:
        inputs_made()
        return
    away = workdir.parent / f"{workdir.name}_truth"
    truths = sorted((workdir / "resources" / "captures").rglob("gt"))
    assert truths, "the tiny captures hold no gt/ folder"
    for truth in truths:
        (away / truth.relative_to(workdir)).parent.mkdir(parents=True, exist_ok=True)
        truth.rename(away / truth.relative_to(workdir))
    inputs_made()
    try:
        snakemake(workdir, TINY_CONFIG, timeout=1800)
    finally:
        for truth in truths:
            (away / truth.relative_to(workdir)).rename(truth)
        shutil.rmtree(away)


class TinyRunBuilder:
    """The tiny run (build_tiny_run) in `workdir`, made by a background thread of one test process and waited for
    by any: `start()` in the process that builds it, `result()` in every one that needs it. With `made`, `workdir`
    is a finished run to take as it is."""

    def __init__(self, workdir: Path, made: bool = False):
        self.workdir, self.made = workdir, made
        self.done, self.failed = workdir.with_name("tiny_run.done"), workdir.with_name("tiny_run.failed")
        self.inputs_done = workdir.with_name("tiny_run.inputs")
        self.thread: threading.Thread | None = None

    def start(self, stages: bool = True) -> None:
        """Build it in a background thread; without `stages`, only its generated inputs (build_tiny_run)."""
        self.thread = threading.Thread(target=self._build, args=(stages,), name="tiny run", daemon=True)
        self.thread.start()

    def _build(self, stages: bool) -> None:
        try:
            build_tiny_run(self.workdir, self.inputs_done.touch, stages)
            if stages:
                self.done.touch()
        except BaseException:
            self.failed.write_text(traceback.format_exc())

    def result(self, timeout: float = 3600) -> Path:
        """The working directory of the finished run; raises with the builder's error where it failed."""
        return self._wait(self.done, timeout)

    def inputs(self, timeout: float = 3600) -> Path:
        """The working directory once its generated inputs are complete (build_tiny_run's `inputs_made`)."""
        return self._wait(self.inputs_done, timeout)

    def _wait(self, marker: Path, timeout: float) -> Path:
        if self.made:
            return self.workdir
        deadline = time.monotonic() + timeout
        while not (marker.exists() or self.failed.exists()):
            if time.monotonic() > deadline:
                raise TimeoutError(f"the tiny run in {self.workdir} was not made within {timeout:.0f} s")
            time.sleep(1.0)
        if self.failed.exists():
            raise RuntimeError(f"the tiny run failed:\n{self.failed.read_text()}")
        return self.workdir

    def join(self) -> None:
        if self.thread is not None:
            self.thread.join()


@functools.cache
def start_test_slurm() -> None:
    """Snakemake's SLURM executor plugin runs `scontrol show config` each time Snakemake starts, and where a SLURM
    client is installed but no controller answers, that waits about 10 s. Where a client is installed, start the
    tests' single-node SLURM once (.ci/slurm.sh, the SLURM test's; it leaves a running one as it is), so that a start
    takes a second. Where it cannot start (not root), the runs only start slower."""
    if shutil.which("sacct") is None:
        return
    with open(Path(tempfile.gettempdir()) / "smplxlite-test-slurm.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # parallel test processes start it one at a time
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


# columns of the stages' tables that hold measured times, not results
TIME_COLUMNS = r"seconds|_s$"


def results_table(path: Path, ignored: str = TIME_COLUMNS) -> pd.DataFrame:
    """A stage's TSV table without the columns matching `ignored` (default: its measured times)."""
    table = pd.read_csv(path, sep="\t")
    return table.drop(columns=table.columns[table.columns.str.contains(ignored)])


def remove_output(path: Path) -> None:
    """Delete an output file or folder where it exists, so that the next run must make it."""
    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def different_files(expected, actual, ignored: str = TIME_COLUMNS) -> list[str]:
    """Files of `expected` (a file or a folder) whose bytes differ in `actual`; a table is compared without the
    columns matching `ignored` (default: its times, measured, not computed) and in any row order."""
    files = sorted(path for path in expected.rglob("*") if path.is_file()) if expected.is_dir() else [expected]
    different = []
    for want in files:
        if want.name == ".snakemake_timestamp":
            continue
        got = actual / want.relative_to(expected) if expected.is_dir() else actual
        if not got.is_file():
            different.append(str(got))
        elif want.suffix == ".tsv":
            tables = [results_table(path, ignored) for path in (want, got)]
            tables = [table.sort_values(list(table.columns)).reset_index(drop=True) for table in tables]
            if not tables[0].equals(tables[1]):
                different.append(str(got))
        elif want.read_bytes() != got.read_bytes():
            different.append(str(got))
    return different


def temporary_files(results: Path) -> list[Path]:
    """Files and folders under results/ with hidden names: the atomic writers' temporaries
    (smplxlite.io.atomic.partial_name), Snakemake's own timestamps left out."""
    return [path for path in results.rglob(".*") if path.name != ".snakemake_timestamp"]


# float arrays of two runs of a stage differ in their last bits where the stage sums in threads (Lite-D: 5e-13 m),
# which can move the 7th digit that OBJ files keep
FLOAT_TOLERANCE = {"rtol": 2e-6, "atol": 1e-9}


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
        pd.testing.assert_frame_equal(results_table(actual), results_table(expected), obj=str(actual))
    else:
        assert actual.read_bytes() == expected.read_bytes(), actual


def _assert_same_array(got: np.ndarray, want: np.ndarray, where: str) -> None:
    assert got.dtype == want.dtype and got.shape == want.shape, where
    if want.dtype.kind == "f":
        np.testing.assert_allclose(got, want, **FLOAT_TOLERANCE, err_msg=where)
    else:
        np.testing.assert_array_equal(got, want, err_msg=where)


class RELATIVE(float):
    """A tolerance that is a fraction of the expected value."""


def same_scans(expected: Path, actual: Path) -> None:
    """Open3D's Poisson builds its octree in threads: two runs give the same vertices (to 10 um, far below the scan's
    millimetres; measured 0.7 and 1.1 um) in another order, and their faces may differ by one in 10^4 (measured: 1 of
    52 283), which moves a hole's measured width by up to 1 mm (measured 0.5 mm)."""
    for want_path in sorted(expected.glob("*.ply")):
        want, got = read_mesh(want_path), read_mesh(actual / want_path.name)
        distance = max(
            cKDTree(want.vertices).query(got.vertices)[0].max(), cKDTree(got.vertices).query(want.vertices)[0].max()
        )
        assert len(got.vertices) == len(want.vertices) and distance < 1e-5, f"{want_path.name}: {distance * 1e6:.2f} um"
        assert abs(len(got.faces) - len(want.faces)) <= max(1, len(want.faces) // 10_000), want_path.name
    _same_table(expected / "summary.tsv", actual / "summary.tsv", {"faces": RELATIVE(1e-4), "hole_mm": 1.0})


def same_body_fits(expected: Path, actual: Path) -> None:
    """L-BFGS over threaded float sums ends at slightly other parameters (betas differ by up to 0.01): the fit's
    distances to the keypoints agree within 0.5 mm (measured 0.21 mm)."""
    _same_table(expected / "summary.tsv", actual / "summary.tsv", {"_mm": 0.5})


def same_textures(expected: Path, actual: Path) -> None:
    """The refinement's threaded sums move a few vertices and texels apart: PSNR within 0.01 dB (measured 6e-4),
    SSIM within 0.001, the photometric loss within 1 % (measured 0.12 %), the mean vertex 0.01 mm apart (measured
    0.002) and none over 5 mm (measured 3.7 mm), the mean texel 0.001 apart (measured 4e-5)."""
    tolerances = {"psnr": 0.01, "ssim": 0.001, "move_mm": 0.01, "photometric": RELATIVE(0.01)}
    _same_table(expected / "summary.tsv", actual / "summary.tsv", tolerances)
    for want_path in sorted(expected.glob("*.obj")):
        want, got = read_mesh(want_path), read_mesh(actual / want_path.name)
        moved = np.linalg.norm(got.vertices - want.vertices, axis=1)
        assert moved.mean() < 1e-5 and moved.max() < 5e-3, f"{want_path.name}: {moved.mean() * 1e3:.4f} mm"
        assert np.abs(got.texture - want.texture).mean() < 1e-3, want_path.name


def same_avatars(expected: Path, actual: Path) -> None:
    """CPU training is not bitwise repeatable (threaded convolutions): the logged losses and KL agree within 0.1 %
    (measured 0.06 %), the raw KL before free bits, of values near 0.01, within 1 % (measured 0.4 %), and the KL per
    latent dimension (values of 0.0001 to 0.03) within 0.001 (measured 0.00014); the weights are not compared."""
    losses = {"kl_raw": RELATIVE(1e-2), "loss|geometry|texture|laplacian|kl": RELATIVE(1e-3)}
    _same_table(expected / "training.tsv", actual / "training.tsv", losses)
    _same_table(expected / "latent.tsv", actual / "latent.tsv", {"kl|mu_variance": 1e-3})


def same_lited_metrics(expected: Path, actual: Path) -> None:
    """Lite-D starts from the body fit, and a rerun body fit ends at slightly other parameters: the fits' distances
    to the scan agree within 1 mm (measured 0.47 mm), their F-score and matched share within 0.01 (measured 0.003),
    their distortions (values of 0.05 to 0.14) within 0.03 (measured 0.009 and 0.011 in two runs), their flipped
    faces exactly."""
    tolerances = {"_mm$": 1.0, "fscore|matched": 0.01, "distortion": 0.03}
    _same_table(expected / "summary.tsv", actual / "summary.tsv", tolerances)


# how the outputs of two runs of a rule's job on the same input are compared (docs/reliability.md, repeatability)
RUN_TO_RUN = {
    "scan": same_scans,
    "body_fit": same_body_fits,
    "lited": assert_same_output,
    "scan_texture": same_textures,
    "avatar": same_avatars,
}


def _same_table(expected: Path, actual: Path, tolerances: dict[str, float]) -> None:
    """The same rows and columns; the columns matching a pattern of `tolerances` within its tolerance (absolute, or
    a RELATIVE one: a fraction of the expected value), the other columns but time columns equal."""
    want, got = pd.read_csv(expected, sep="\t"), pd.read_csv(actual, sep="\t")
    assert list(got.columns) == list(want.columns) and len(got) == len(want), actual
    for column in want.columns:
        if re.search(TIME_COLUMNS, column):
            continue
        pattern = next((pattern for pattern in tolerances if re.search(pattern, column)), None)
        if pattern is None:
            pd.testing.assert_series_equal(got[column], want[column], obj=f"{actual}: {column}")
            continue
        difference = (got[column] - want[column]).abs()
        tolerance = tolerances[pattern]
        allowed = tolerance * want[column].abs() if isinstance(tolerance, RELATIVE) else tolerance
        assert (difference <= allowed + 1e-12).all(), f"{actual}: {column} differs by {difference.max()}"
