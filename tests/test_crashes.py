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
from datetime import datetime
from pathlib import Path

import pytest

from tests.workflow_runs import RUN_TO_RUN, snakemake, start_test_slurm, temporary_files

pytestmark = pytest.mark.slow

# scan, body fit, Lite-D, scan texture and avatar training: (rule, output and log of s01/greeting's job)
LONG_JOBS = [
    (rule, output, f"logs/{job}.log")
    for rule, output, job in (
        ("scan", "results/s01/greeting/scan/000000", "s01/greeting/scan/000000"),
        ("body_fit", "results/s01/greeting/body_fit", "s01/greeting/body_fit"),
        ("lited", "results/s01/greeting/lited/000000", "s01/greeting/lited/000000"),
        ("scan_texture", "results/s01/greeting/scan_textured/000000", "s01/greeting/scan_texture/000000"),
        ("avatar", "results/s01/avatar", "s01/avatar"),
    )
]


# The kill falls at a seeded random point of the job's work: after its k-th log line and a seeded fraction, under
# KILL_GAP, of the time that the unfaulted run took from that line to the next one written at least MIN_GAP s later,
# or as soon as that next line is written, whichever comes first (the rerun may run several times faster than the
# unfaulted run did, beside other jobs). k is drawn from the lines whose next line was followed by at least
# MIN_WORK_AFTER s more of logged work, so that the job is still working when the kill lands (the kill follows that
# line within the 20 ms poll, so a second is margin enough on a machine several times faster; 2 s left the tiny scan
# job, three frames of 1.5 s on a quiet machine, no point at all). Counting lines rather
# than seconds keeps the point inside the job however busy the machine was when either run ran. Progress lines
# ('k of n, ... s elapsed') are not counted: they are written at most every 10 s, so how many a run writes depends
# on its speed.
KILL_GAP = 0.5
MIN_GAP = 0.5
MIN_WORK_AFTER = 1.0
_STAMP = re.compile(r"^(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3}) ")
_PROGRESS = re.compile(r": \d+ of \d+, [\d.]+ s elapsed, ")


def work_lines(path: Path) -> list[str]:
    """The lines of a job's log that its work writes, whatever its speed: all but the progress lines."""
    return [line for line in path.read_text().splitlines() if not _PROGRESS.search(line)] if path.exists() else []


def kill_point(log: Path, seed: str) -> tuple[int, float, int]:
    """(lines, seconds, latest): kill `seconds` after the rerun's log holds `lines` lines, or once it holds `latest`,
    from the unfaulted run's `log`."""
    times = []
    for line in work_lines(log):
        stamp = _STAMP.match(line)
        times.append(datetime.strptime(stamp.group(1), "%Y-%m-%d %H:%M:%S,%f").timestamp() if stamp else None)
    known = [(k, t) for k, t in enumerate(times) if t is not None]
    end = max(t for _, t in known)
    points = {}
    for k, t in known:
        following = next(((j, u) for j, u in known if u >= t + MIN_GAP), None)
        if following is not None and end - following[1] >= MIN_WORK_AFTER:
            # after line k + 1 (1-based): the wait for the next later line, and that line's count
            points[k + 1] = (following[1] - t, following[0] + 1)
    assert points, f"{log}: no two log lines {MIN_GAP} s apart, {MIN_WORK_AFTER} s before its end, to kill between"
    rng = random.Random(seed)
    after = rng.choice(sorted(points))
    gap, latest = points[after]
    return after, rng.uniform(0, KILL_GAP) * gap, latest


@pytest.mark.parametrize("rule, output, log", LONG_JOBS, ids=[job[0] for job in LONG_JOBS])
def test_a_killed_job_is_rerun_to_the_uninterrupted_result(rule, output, log, tiny_run, tmp_path):
    work = tmp_path / "run"
    shutil.copytree(tiny_run, work, symlinks=True)
    shutil.rmtree(work / output)
    (work / log).unlink()
    lines, delay, latest = kill_point(tiny_run / log, rule)

    start_test_slurm()
    command = [sys.executable, "-m", "snakemake", "--cores", "1", "--configfile=config/tiny/config.yaml", output]
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    job = subprocess.Popen(command, cwd=work, start_new_session=True, **quiet)  # its own group, killed whole
    deadline = time.monotonic() + 300
    while job.poll() is None and time.monotonic() < deadline and len(work_lines(work / log)) < lines:
        time.sleep(0.02)
    kill_at = time.monotonic() + delay
    while job.poll() is None and time.monotonic() < kill_at and len(work_lines(work / log)) < latest:
        time.sleep(0.02)
    assert job.poll() is None, f"{rule}: the run ended before the kill after log line {lines} and {delay:.1f} s"
    os.killpg(job.pid, signal.SIGKILL)
    job.wait()

    # what a person does after a crash: the killed Snakemake left its lock (and the job's output marked incomplete)
    snakemake(work, "--configfile=config/tiny/config.yaml", "--unlock")
    result = snakemake(work, "--configfile=config/tiny/config.yaml", "--rerun-incomplete", output)
    assert rule in result.stdout + result.stderr, f"{rule} was not rerun"
    RUN_TO_RUN[rule](tiny_run / output, work / output)
    assert not temporary_files(work / "results"), f"{rule}: temporary files left"
