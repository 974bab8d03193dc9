"""Crash safety (docs/reliability.md): each long job type, killed with SIGKILL at a random point together with the
Snakemake that runs it (a lost node, the OOM killer), is rerun by `snakemake --unlock` and then `snakemake
--rerun-incomplete` (the local profile's setting) and ends as an uninterrupted run ends; no temporary file is left in
results/."""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from tests.workflow_runs import RUN_TO_RUN, snakemake, start_test_slurm, temporary_files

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


# the kill falls at a seeded random fraction of the job's time in the unfaulted run
KILL_FRACTIONS = (0.2, 0.8)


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
    RUN_TO_RUN[rule](tiny_run / output, work / output)
    assert not temporary_files(work / "results"), f"{rule}: temporary files left"
