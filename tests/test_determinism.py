"""Repeatability (docs/reliability.md): the synthetic generator, and the stages whose libraries allow it, write
byte-identical outputs when they run again on the same inputs with the same config and seed. The stages that do not
(threaded sums in Open3D's Poisson, the body fit, Lite-D, the texture refinement of scans and of Lite-D, the
avatar's training) keep the tolerances of tests/test_crashes.py."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest

from tests.workflow_runs import (
    RUN_TO_RUN,
    TIME_COLUMNS,
    different_files,
    remove_output,
    same_lited_metrics,
    snakemake,
)

pytestmark = pytest.mark.slow

# the ChArUco calibration's files; the per-frame stages repeat in test_results_do_not_depend_on_frames_per_job
# (its 1-frame chunks against the tiny run's 3-frame ones), the capture check in tests/test_bad_inputs.py's mends
REPEATABLE = {
    f"calibration {name}": f"results/calibration/tiny_calibration/{name}"
    for name in ("cameras.json", "intri.yml", "extri.yml", "report.json")
}
GENERATED = "resources/captures/tiny/s01/greeting"


def test_the_generator_and_the_calibration_repeat_their_outputs_byte_for_byte(tiny_run, tmp_path):
    work = tmp_path / "run"
    shutil.copytree(tiny_run, work, symlinks=True)
    for output in REPEATABLE.values():
        remove_output(work / output)
    snakemake(work, "--configfile=config/tiny/config.yaml", *REPEATABLE.values())
    # then the generator, whose capture every stage above reads (so that it runs last)
    shutil.rmtree(work / GENERATED)
    snakemake(work, "--configfile=config/tiny/config.yaml", GENERATED)
    outputs = {**REPEATABLE, "synthetic_capture": GENERATED}
    different = {name: different_files(tiny_run / output, work / output) for name, output in outputs.items()}
    assert not any(different.values()), {name: files[:2] for name, files in different.items() if files}


# per-frame stages of s01/greeting compared between chunkings, and how (RUN_TO_RUN, or byte for byte)
CHUNKED = ("segmentation", "stereo", "keypoints2d", "triangulation", "scan", "lited")


# columns that count work, not results: the triangulation draws its hypotheses in rounds over a chunk's frames
CHUNK_WORK = {stage: TIME_COLUMNS for stage in CHUNKED} | {"triangulation": rf"{TIME_COLUMNS}|^hypotheses$"}


def test_results_do_not_depend_on_frames_per_job(tiny_run, tmp_path):
    """The tiny run's 3 frames per job against 1 frame per job: every frame's files the same, byte for byte where the
    stage repeats so (segmentation, stereo, 2D keypoints, triangulation), the scans within their run-to-run
    tolerance; the body fit, which reads every chunk and so runs again, within its own, and Lite-D, which starts from
    it, within the body fit's effect on it."""
    work = tmp_path / "run"
    shutil.copytree(tiny_run, work, symlinks=True)
    chunks = ("000000", "000001", "000002")
    targets = [f"results/s01/greeting/{stage}/{chunk}" for stage in CHUNKED for chunk in chunks]
    for stage in CHUNKED:
        shutil.rmtree(work / "results/s01/greeting" / stage)
    snakemake(work, "--configfile=config/tiny/config.yaml", *targets, "--config", "frames_per_job=1")
    for stage in CHUNKED:
        merged = _merged([work / "results/s01/greeting" / stage / chunk for chunk in chunks], tmp_path / stage)
        expected = tiny_run / "results/s01/greeting" / stage / "000000"
        if stage == "lited":  # on the body fit that the new chunks made run again
            same_lited_metrics(expected, merged)
        elif stage in RUN_TO_RUN:
            RUN_TO_RUN[stage](expected, merged)
        else:
            assert not different_files(expected, merged, ignored=CHUNK_WORK[stage]), stage
    RUN_TO_RUN["body_fit"](tiny_run / "results/s01/greeting/body_fit", work / "results/s01/greeting/body_fit")


def _merged(chunks: list, into):
    """The files of chunk folders in one folder, and their summary.tsv rows in one table, as one chunk of all their
    frames writes them."""
    tables = []
    for chunk in chunks:
        for path in chunk.rglob("*"):
            if path.is_file() and path.name not in ("summary.tsv", ".snakemake_timestamp"):
                (into / path.relative_to(chunk)).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy(path, into / path.relative_to(chunk))
        if (chunk / "summary.tsv").is_file():
            tables.append(pd.read_csv(chunk / "summary.tsv", sep="\t"))
    if tables:
        pd.concat(tables).to_csv(into / "summary.tsv", sep="\t", index=False)
    return into
