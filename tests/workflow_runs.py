"""Helpers of the workflow tests: a temporary copy of the workflow and Snakemake through its command line."""

from __future__ import annotations

import functools
import shutil
import subprocess
import sys
from pathlib import Path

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
