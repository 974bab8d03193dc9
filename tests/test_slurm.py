"""The tiny configuration through a real SLURM with the project's profile, against a local run of the same.

.ci/slurm.sh starts a single-node SLURM on this machine (slurmctld, slurmd and munge, as root): partitions `cpu` and
`gpu`, one stand-in GPU. Where it cannot start, the test fails with the reason; it is not skipped.

The SLURM run shortens the iterative refinements (SHORTENED_SETTINGS: Lite-D's updates, the texture refinements,
the avatar's epochs), which are most of a tiny run's time and which a second full run on the test machine's two
cores would repeat beside the local one. The stages before them (the calibration, the capture chains, the body
fit) run as in the local run and their tables are compared number for number; the stages from the shortened ones on
are compared by their files and their tables' rows, columns and text.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.workflow_runs import REPO, copy_workflow, snakemake

# tables that are not results: optimisation traces, whose steps differ between runs of a non-deterministic start,
# and the run's time per rule
NOT_COMPARED = {"training.tsv", "latent.tsv", "stages.tsv", "rule_costs.tsv"}
# the SLURM run's settings on top of the tiny configuration, and the results folders of the stages that they or
# their outputs feed, whose numbers are not compared
SHORTENED_SETTINGS = """\
lited: {correspondence_updates: 1, gauss_newton_steps: 1, shift_updates: 1}
texture: {scan_iterations: 4, lite_iterations: 4}
avatar: {epochs: 1}
"""
SHORTENED = {"scan_textured", "lited", "lited_textured", "evaluation", "avatar", "avatar_data", "avatar_evaluation"}
# metric columns and the difference two runs of the pipeline may show (see compare_tables)
METRIC_TOLERANCES = ((r"psnr", 1.0), (r"ssim", 0.03), (r"_mm$", 1.5), (r"fscore", 0.02), (r"^matched$", 0.02))


def start_slurm() -> tuple[int, int]:
    """Start (or find) the single-node SLURM; the node's CPUs and memory (MB)."""
    started = subprocess.run(["bash", str(REPO / ".ci" / "slurm.sh")], capture_output=True, text=True, timeout=600)
    assert started.returncode == 0, f"SLURM did not start:\n{started.stdout}\n{started.stderr}"
    node = subprocess.run(["sinfo", "--noheader", "-o", "%c %m"], capture_output=True, text=True, check=True)
    cpus, memory_mb = node.stdout.split()[:2]
    return int(cpus), int(memory_mb)


def result_files(workdir: Path) -> set[str]:
    return {
        path.relative_to(workdir).as_posix()
        for path in (workdir / "results").rglob("*")
        if path.is_file() and "benchmarks" not in path.parts
    }


@pytest.mark.slow
def test_tiny_config_through_slurm_gives_the_outputs_of_a_local_run(tiny_run_inputs, tiny_run_builder, tmp_path):
    cpus, memory_mb = start_slurm()
    workdir = copy_workflow(tmp_path / "slurm")
    # the generated inputs (body models, the synthetic capture without its truth and the calibration session) as the
    # local run made them, file times kept: the stages from the calibration on run through SLURM, beside the local run
    shutil.copytree(tiny_run_inputs / "resources", workdir / "resources", symlinks=True)
    (workdir / "config" / "shortened.yaml").write_text(SHORTENED_SETTINGS)
    configs = ("--configfile", "config/tiny/config.yaml", "config/shortened.yaml")
    # the node's size caps the group jobs; squeue answers without slurmdbd (sacct has no records here)
    command = [
        *("timeout", "-k", "10", "1500"),
        *(sys.executable, "-m", "snakemake", "--profile", "profiles/slurm", *configs),
        *("--cores", str(cpus), "--resources", f"mem_mb={memory_mb}"),
        *("--slurm-status-command", "squeue", "--slurm-init-seconds-before-status-checks", "2"),
        "--slurm-no-account",
    ]
    # the node's jobs run with their rules' threads (2) beside the local run and the other test process on the
    # machine's 2 cores: OpenMP threads that wait by spinning took the avatar's evaluation from 31 to 140 s of CPU
    environment = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE"}
    run = subprocess.run(command, cwd=workdir, capture_output=True, text=True, env=environment)
    log = run.stdout + run.stderr
    assert run.returncode == 0, log[-20000:]

    assert "rule synthetic_capture:" not in log and "rule body_model_anny:" not in log
    submitted = re.findall(r"has been submitted with SLURM jobid (\d+)", log)
    jobs = int(re.search(r"^total\s+(\d+)$", log, flags=re.MULTILINE).group(1))
    # the per-chunk chains go as group jobs (both actions' 14 capture jobs in one, their 4 Lite-D jobs in another),
    # the table rules and the run summary run on the submitting side: 33 jobs, 13 submissions (the calibration, 2
    # body fits, 2 evaluations, the mean texture, the avatar's dataset, its rig's poses, training and evaluation, the
    # driving, and the 2 groups)
    assert "Group job capture" in log and "Group job fit" in log
    assert (jobs, len(submitted)) == (33, 13), log[-20000:]
    assert re.search(r"localrule avatar_tables:", log)
    # avatar training asked for the GPU partition and a GPU; SLURM gave it one, the job saw no CUDA device
    avatar = log[log.index("rule avatar:") :]
    assert "slurm_partition=gpu" in avatar[:2000] and "gpu=1" in avatar[:2000]
    training_log = (workdir / "logs" / "s01" / "avatar.log").read_text()
    assert "on cpu" in training_log, training_log[:2000]

    tiny_run = tiny_run_builder.result()
    assert result_files(workdir) == result_files(tiny_run)
    compare_tables(workdir, tiny_run)
    rerun = snakemake(workdir, "-n", *configs)
    assert "Nothing to be done" in rerun.stdout + rerun.stderr


def compare_tables(workdir: Path, reference: Path) -> None:
    """Every results table of `workdir` has the rows, columns and text of its copy in `reference`, and outside the
    SHORTENED stages its metrics agree within what two runs of this pipeline on one machine differ by: threaded sums
    (the body fit's L-BFGS, torch's kernels) differ with the job's threads, 1 locally and 2 on the node, which moves
    everything after them a little (up to 0.6 mm on the body fit and Lite-D, 0.4 dB on a view's PSNR, 0.9 mm on the
    avatar's chamfer, measured with full-length refinements while the scans' Poisson was threaded too).
    Optimisation traces (avatar training and latent logs, body-fit stages) and times are left out."""
    for path in sorted((reference / "results").rglob("*.tsv")):
        relative = path.relative_to(reference)
        if "benchmarks" in relative.parts or relative.name in NOT_COMPARED:
            continue
        ours, theirs = (pd.read_csv(root / relative, sep="\t") for root in (workdir, reference))
        assert list(ours.columns) == list(theirs.columns), relative
        assert len(ours) == len(theirs), relative
        metrics_compared = not SHORTENED & set(relative.parts)
        for column in theirs.columns:
            if not pd.api.types.is_numeric_dtype(theirs[column]):
                assert ours[column].tolist() == theirs[column].tolist(), (relative, column)
                continue
            if not metrics_compared:
                continue
            tolerance = next((value for pattern, value in METRIC_TOLERANCES if re.search(pattern, column)), None)
            if tolerance is not None:
                difference = np.abs(ours[column].to_numpy(float) - theirs[column].to_numpy(float))
                assert np.all((difference <= tolerance) | np.isnan(difference)), (relative, column, difference.max())
