"""Crash safety (docs/reliability.md): each long job type, killed with SIGKILL at a random point together with the
Snakemake that runs it (a lost node, the OOM killer), is rerun by `snakemake --unlock` and then `snakemake
--rerun-incomplete` (the local profile's setting) and ends as an uninterrupted run ends; no temporary file is left in
results/."""

from __future__ import annotations

import os
import random
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.spatial import cKDTree

from smplxlite.io import read_mesh
from tests.workflow_runs import TIME_COLUMNS, assert_same_output, snakemake, start_test_slurm, temporary_files

pytestmark = pytest.mark.slow

# scan, body fit, Lite-D, scan texture and avatar training: (rule, output, log and benchmark of s01/greeting's job)
LONG_JOBS = [
    (rule, output, f"logs/{job}.log", f"results/benchmarks/{job}.tsv")
    for rule, output, job in (
        ("scan", "results/s01/greeting/scan/000000", "s01/greeting/scan/000000"),
        ("body_fit", "results/s01/greeting/body_fit", "s01/greeting/body_fit"),
        ("lited", "results/s01/greeting/lited/000000", "s01/greeting/lited/000000"),
        ("scan_texture", "results/s01/greeting/scan_textured/000000", "s01/greeting/scan_texture/000000"),
        ("avatar", "results/s01/avatar", "s01/avatar"),
    )
]


class RELATIVE(float):
    """A tolerance that is a fraction of the expected value."""


# the kill falls at a seeded random fraction of the job's time in the unfaulted run
KILL_FRACTIONS = (0.2, 0.8)


def same_scans(expected: Path, actual: Path) -> None:
    """Open3D's Poisson builds its octree in threads: two runs give the same vertices (to 1 um, measured 0.7 um) in
    another order, and their faces may differ by one in 10^4 (measured: 1 of 52 283), which moves a hole's measured
    width by up to 1 mm (measured 0.5 mm)."""
    for want_path in sorted(expected.glob("*.ply")):
        want, got = read_mesh(want_path), read_mesh(actual / want_path.name)
        distance = max(
            cKDTree(want.vertices).query(got.vertices)[0].max(), cKDTree(got.vertices).query(want.vertices)[0].max()
        )
        assert len(got.vertices) == len(want.vertices) and distance < 1e-6, f"{want_path.name}: {distance * 1e6:.2f} um"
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
    (measured 0.06 %) and the per-dimension KL within 1 % (measured 0.4 %); the weights are not compared."""
    _same_table(
        expected / "training.tsv", actual / "training.tsv", {"loss|geometry|texture|laplacian|kl": RELATIVE(1e-3)}
    )
    _same_table(expected / "latent.tsv", actual / "latent.tsv", {"kl|mu_variance": RELATIVE(1e-2)})


# how each job type's output is compared with the uninterrupted run's (docs/reliability.md, determinism)
SAME_AS_UNINTERRUPTED = {
    "scan": same_scans,
    "body_fit": same_body_fits,
    "lited": assert_same_output,
    "scan_texture": same_textures,
    "avatar": same_avatars,
}


@pytest.mark.parametrize("rule, output, log, benchmark", LONG_JOBS, ids=[job[0] for job in LONG_JOBS])
def test_a_killed_job_is_rerun_to_the_uninterrupted_result(rule, output, log, benchmark, tiny_run, tmp_path):
    work = tmp_path / "run"
    shutil.copytree(tiny_run, work, symlinks=True)
    shutil.rmtree(work / output)
    (work / log).unlink()
    seconds = float(pd.read_csv(tiny_run / benchmark, sep="\t").s.iloc[0])
    delay = seconds * random.Random(rule).uniform(*KILL_FRACTIONS)

    start_test_slurm()
    command = [sys.executable, "-m", "snakemake", "--cores", "1", "--configfile=config/tiny/config.yaml", output]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    job = subprocess.Popen(command, cwd=work, start_new_session=True, **quiet)  # its own group, killed whole
    deadline = time.monotonic() + 300
    while not (work / log).exists() and job.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the job's log appears when its script starts
    time.sleep(delay)
    assert job.poll() is None, f"{rule}: the run ended before the kill at {delay:.1f} s"
    os.killpg(job.pid, signal.SIGKILL)
    job.wait()

    # what a person does after a crash: the killed Snakemake left its lock (and the job's output marked incomplete)
    snakemake(work, "--configfile=config/tiny/config.yaml", "--unlock")
    result = snakemake(work, "--configfile=config/tiny/config.yaml", "--rerun-incomplete", output)
    assert rule in result.stdout + result.stderr, f"{rule} was not rerun"
    SAME_AS_UNINTERRUPTED[rule](tiny_run / output, work / output)
    assert not temporary_files(work / "results"), f"{rule}: temporary files left"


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
