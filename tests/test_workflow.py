"""Workflow tests through Snakemake's command line, on a temporary copy of the workflow."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from smplxlite.io.lited import read_lited
from smplxlite.io.tables import read_summary, write_summary
from tests.test_capture_layout import make_capture
from tests.workflow_runs import REPO, copy_workflow, snakemake


@pytest.fixture
def workdir(tmp_path):
    return copy_workflow(tmp_path)


def write_config(workdir: Path, **changes) -> Path:
    config = yaml.safe_load((workdir / "config" / "config.yaml").read_text())
    config.update(changes)
    path = workdir / "config" / "test.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def write_sheet(workdir: Path, rows: list[str]) -> Path:
    path = workdir / "config" / "test.tsv"
    header = "subject\taction\tcapture\tcalibration\tfirst_frame\tlast_frame\tsplit"
    path.write_text("\n".join([header, *rows]) + "\n")
    return path


def test_lint_is_clean(workdir):
    result = snakemake(workdir, "--lint")
    assert "Congratulations, your workflow is in a good condition" in result.stdout + result.stderr


def test_snakefmt_is_clean():
    result = subprocess.run(
        [str(Path(sys.executable).with_name("snakefmt")), "--check", "Snakefile", "workflow/rules"],
        cwd=REPO,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_ruff_is_clean():
    result = subprocess.run(
        [str(Path(sys.executable).with_name("ruff")), "check", "."], cwd=REPO, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_dry_run_of_the_default_config(workdir):
    result = snakemake(workdir, "-n")
    for rule in ("body_model_anny", "synthetic_capture", "synthetic_calibration", "capture_check"):
        assert rule in result.stdout, rule


def test_a_missing_real_capture_is_reported_not_dropped_silently(workdir):
    sheet = write_sheet(workdir, ["s1	jump	captures/s1/jump	calibration	0	4	train"])
    result = snakemake(workdir, "-n", f"--configfile={write_config(workdir, captures=str(sheet))}")
    assert (
        "capture s1/jump: captures/s1/jump/rig.yaml not found; its stages are left out" in result.stdout + result.stderr
    )


def test_paper_preset_dry_run_builds_the_full_job_graph(workdir):
    result = snakemake(workdir, "-n", "--configfile=config/paper/config.yaml")
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", result.stdout, flags=re.MULTILINE))
    assert counts["synthetic_capture"] == "75" and counts["synthetic_calibration"] == "1"
    assert counts["capture_check"] == str(75 * 200 // 20)
    assert counts["scan_texture"] == counts["lited_texture"] == str(75 * 200 // 20)
    assert counts["evaluation"] == "75" and counts["mean_texture"] == "5" and counts["dataset_evaluation"] == "1"
    assert counts["avatar_dataset"] == counts["avatar_rig"] == counts["avatar"] == counts["avatar_evaluation"] == "5"
    assert counts["avatar_tables"] == counts["avatar_drive"] == "1" and "avatar_ablation" not in counts


@pytest.mark.slow
def test_tiny_config_runs_from_captures_to_avatars_and_evaluation_then_reruns_nothing(tiny_run):
    workdir = tiny_run
    for action in ("greeting", "walking"):
        report = json.loads((workdir / "results" / "s01" / action / "capture_check" / "000000.json").read_text())
        assert report["frames"] == [0, 1, 2]
        scans = workdir / "results" / "s01" / action / "scan" / "000000"
        assert sorted(path.name for path in scans.glob("*.ply")) == ["000000.ply", "000001.ply", "000002.ply"]
        assert (workdir / "results" / "s01" / action / "stereo" / "000000" / "rectified.json").is_file()
        assert (workdir / "resources" / "captures" / "tiny" / "s01" / action / "contact_sheet.png").is_file()
        keypoints3d = workdir / "results" / "s01" / action / "triangulation" / "000000"
        assert sorted(path.name for path in keypoints3d.glob("*.json")) == ["000000.json", "000001.json", "000002.json"]
        fit = workdir / "results" / "s01" / action / "body_fit"
        assert sorted(path.name for path in (fit / "smpl").glob("*.json")) == [
            "000000.json",
            "000001.json",
            "000002.json",
        ]
        assert (fit / "fit.npz").is_file() and (fit / "summary.tsv").is_file()
        lited = workdir / "results" / "s01" / action / "lited" / "000000"
        assert sorted(path.name for path in lited.glob("*.obj")) == ["000000.obj", "000001.obj", "000002.obj"]
        assert len(list(lited.glob("*_offsets.npy"))) == 3
        assert read_lited(lited, 2)[0].uvs is not None
        for stage, table in (("scan_textured", "scan_texture"), ("lited_textured", "lited_texture")):
            folder = workdir / "results" / "s01" / action / stage / "000000"
            for suffix in (".obj", ".mtl", ".png"):
                assert sorted(path.stem for path in folder.glob(f"0*{suffix}") if "_" not in path.stem) == [
                    "000000",
                    "000001",
                    "000002",
                ], (stage, suffix)
            summary = read_summary(folder, table)
            assert summary.textured.astype(bool).all(), summary
            # the refinement lowers the photometric error of the training views inside their masks; on the scans,
            # whose silhouettes it moves too, it raises their PSNR over the union of the masks above blending alone
            assert (summary.photometric < 0.8 * summary.photometric_start).all(), summary
            if stage == "scan_textured":
                assert (summary.train_psnr > summary.train_psnr_blend).all(), summary
        assert len(list((workdir / "results" / "s01" / action / "lited_textured" / "000000").glob("*_seen.png"))) == 3
        views = read_summary(workdir / "results" / "s01" / action / "evaluation", "evaluation_views")
        assert set(views.model) == {"scan", "lited"} and set(views.split) == {"train", "holdout"}
        assert len(views) == 3 * 2 * 4  # frames x models x RGB cameras
        assert (workdir / "results" / "s01" / action / "evaluation" / "compare.png").is_file()
    assert (workdir / "resources" / "body_models" / "anny_lite" / "lite.json").is_file()
    for name in ("mean_texture.png", "uv_mask.png"):
        assert (workdir / "results" / "s01" / "avatar_data" / name).is_file()
    subjects = pd.read_csv(workdir / "results" / "evaluation" / "subjects.tsv", sep="\t")
    assert list(subjects.subject) == ["s01"] and "scan_holdout_psnr_std" in subjects.columns
    assert "| s01 |" in (workdir / "results" / "evaluation" / "dataset.md").read_text()
    calibration = json.loads((workdir / "results" / "calibration" / "tiny_calibration" / "report.json").read_text())
    assert calibration["method"] == "charuco" and calibration["rms_px"] < 0.3
    avatar = read_summary(workdir / "results" / "s01" / "avatar", "avatar_training")
    assert len(avatar) == 5 * 3 * 3 and avatar.loss.notna().all()  # epochs x training frames x training cameras
    assert (workdir / "results" / "s01" / "avatar" / "model.pt").is_file()
    # training took the poses that avatar_rig fitted, and wrote them beside the model for the evaluation
    fitted = np.load(workdir / "results" / "s01" / "avatar_data" / "rig.npz")
    kept = np.load(workdir / "results" / "s01" / "avatar" / "rig.npz")
    assert sorted(fitted.files) == sorted(kept.files) and all(np.array_equal(fitted[k], kept[k]) for k in fitted.files)
    assert not (workdir / "results" / "s01" / "avatar_checkpoints" / "last.pt").exists()  # removed once trained
    avatar_views = read_summary(workdir / "results" / "s01" / "avatar_evaluation", "avatar_views")
    assert len(avatar_views) == 2 * 3 * 4 * 4  # actions x frames x modes x RGB cameras
    table = pd.read_csv(workdir / "results" / "evaluation" / "avatar.tsv", sep="\t")
    assert set(table["mode"]) == {"reconstruction", "driving", "naive", "oracle"}
    assert set(table.actions) == {"train", "test"} and set(table.split) == {"train", "holdout"}
    assert "| s01 |" in (workdir / "results" / "evaluation" / "avatar.md").read_text()
    drive = workdir / "results" / "avatar_drive"
    assert (drive / "contact_sheet.png").is_file() and (drive / "drive.gif").stat().st_size > 0
    assert (drive / "frames.txt").read_text().splitlines() == ["walking 0", "walking 1", "walking 2"]
    rerun = snakemake(workdir, "-n", "--configfile=config/tiny/config.yaml")
    assert "Nothing to be done" in rerun.stdout + rerun.stderr


def test_a_synthetic_row_must_follow_the_generated_layout(workdir):
    sheet = write_sheet(
        workdir,
        [
            "s01	greeting	resources/captures/demo/elsewhere	resources/captures/demo/calibration	0	2	train"
        ],
    )
    result = snakemake(workdir, "-n", f"--configfile={write_config(workdir, captures=str(sheet))}", check=False)
    assert result.returncode != 0 and "a capture under synthetic.root must be" in result.stdout + result.stderr


def test_chunks_follow_frames_per_job_and_checks_run_once(workdir):
    make_capture(workdir / "captures" / "s1" / "jump", frames=range(5))
    sheet = write_sheet(workdir, ["s1\tjump\tcaptures/s1/jump\tcalibration\t0\t4\ttrain"])
    config = write_config(workdir, captures=str(sheet), frames_per_job=2)
    targets = [f"results/s1/jump/capture_check/{chunk}.json" for chunk in ("000000", "000002", "000004")]
    dry = snakemake(workdir, "-n", f"--configfile={config}")
    assert all(target in dry.stdout for target in targets), dry.stdout
    snakemake(workdir, f"--configfile={config}", *targets)
    assert yaml.safe_load((workdir / targets[2]).read_text())["frames"] == [4]
    assert yaml.safe_load((workdir / targets[0]).read_text())["frames"] == [0, 1]
    rerun = snakemake(workdir, "-n", f"--configfile={config}", *targets)
    assert "Nothing to be done" in rerun.stdout + rerun.stderr


def test_incomplete_capture_stops_the_check_with_the_file_named(workdir):
    root = make_capture(workdir / "captures" / "s1" / "jump", frames=range(2))
    (root / "rgb" / "rgb_01" / "000001.png").unlink()
    sheet = write_sheet(workdir, ["s1\tjump\tcaptures/s1/jump\tcalibration\t0\t1\ttrain"])
    config = write_config(workdir, captures=str(sheet))
    result = snakemake(workdir, f"--configfile={config}", "results/s1/jump/capture_check/000001.json", check=False)
    assert result.returncode != 0
    log = (workdir / "logs" / "s1" / "jump" / "capture_check" / "000001.log").read_text()
    assert "rgb_01/000001.png: camera 'rgb_01' frame 1 is missing" in log
    assert not (workdir / "results" / "s1" / "jump" / "capture_check" / "000001.json").exists()


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"frames_per_job": 0}, "0 is less than the minimum of 1"),
        ({"body_model": {"name": "smpl"}}, "'smpl' is not one of ['anny', 'smplx']"),
        ({"unknown_key": 1}, "Additional properties are not allowed ('unknown_key' was unexpected)"),
    ],
)
def test_bad_config_is_rejected_at_start_up(workdir, changes, message):
    result = snakemake(workdir, "-n", f"--configfile={write_config(workdir, **changes)}", check=False)
    assert result.returncode != 0 and message in result.stdout + result.stderr


@pytest.mark.parametrize(
    "row, message",
    [
        ("s1\tjump\tcap\tcal\t0\t4\tvalidation", "'validation' is not one of ['train', 'test']"),
        ("s1\tjump\tcap\tcal\t5\t4\ttrain", "row 1 (s1/jump): first_frame 5 is after last_frame 4"),
        ("s 1\tjump\tcap\tcal\t0\t4\ttrain", "does not match"),
    ],
)
def test_bad_sheet_is_rejected_at_start_up(workdir, row, message):
    config = write_config(workdir, captures=str(write_sheet(workdir, [row])))
    result = snakemake(workdir, "-n", f"--configfile={config}", check=False)
    assert result.returncode != 0 and message in result.stdout + result.stderr


def test_smplx_without_a_file_says_what_to_set(workdir):
    config = write_config(workdir, body_model={"name": "smplx"})
    result = snakemake(workdir, "-n", f"--configfile={config}", check=False)
    assert result.returncode != 0 and "body_model.smplx.path is not set" in result.stdout + result.stderr


def test_smplx_conversion_rule_runs_on_a_user_file(workdir, smplx_file):
    config = write_config(
        workdir, body_model={"name": "smplx", "smplx": {"path": str(smplx_file), "hidden_directions": 6}}
    )
    snakemake(workdir, f"--configfile={config}", "resources/body_models/smplx/model.npz")
    from smplxlite.body import load_body_model

    model = load_body_model(workdir / "resources" / "body_models" / "smplx" / "model.npz")
    assert model.num_vertices == 10475 and model.meta["source"] == "SMPL-X"


@pytest.mark.slow
def test_anny_conversion_rule_writes_model_and_report_then_reruns_nothing(workdir):
    config = write_config(
        workdir, body_model={"name": "anny", "anny": {"shape_phenotypes": 40, "regressor_phenotypes": 30}}
    )
    target = "resources/body_models/anny/model.npz"
    snakemake(workdir, f"--configfile={config}", target)
    from smplxlite.body import load_body_model

    model = load_body_model(workdir / target)
    report = json.loads((workdir / "resources" / "body_models" / "anny" / "conversion.json").read_text())
    assert model.num_vertices == report["vertices"] == 13718 and model.num_shape == 16
    assert "joint regressor on 20 held-out phenotypes" in (workdir / "logs" / "body_model" / "anny.log").read_text()
    rerun = snakemake(workdir, f"--configfile={config}", target)
    assert "Nothing to be done" in rerun.stdout + rerun.stderr


def test_the_run_summary_names_fits_and_lited_results(tmp_path):
    from smplxlite.workflow.summary import summarise

    results = tmp_path / "results" / "s1" / "jump"
    write_summary(
        results / "body_fit",
        "body_fit",
        [{"frame": 0, "body_distance_mm": 9, "hands_distance_mm": 11, "face_distance_mm": 8}],
    )
    write_summary(
        results / "lited" / "000000",
        "lited",
        [
            {"frame": 0, "fitted": True, "chamfer_mm": 4, "start_chamfer_mm": 9, "matched": 0.6},
            {"frame": 1, "fitted": False},
        ],
    )
    lines = "\n".join(summarise(tmp_path))
    assert "1 frames, body 9.0 mm, hands 11.0 mm, face 8.0 mm" in lines
    assert (
        "1 of 2 frames fitted, chamfer to the scan 4.00 mm (from 9.00 mm at the body fit), 60% of vertices matched"
        in lines
    )


def test_the_conda_environment_holds_the_pinned_dependencies_and_no_path():
    # Snakemake creates it from a copy under .snakemake/conda/, where a relative path would point elsewhere
    environment = yaml.safe_load((REPO / "envs" / "smplxlite.yaml").read_text())
    pip = next(entry["pip"] for entry in environment["dependencies"] if isinstance(entry, dict))
    assert not [line for line in pip if line.startswith(("-", ".", "/", "file:"))]
    requirements = [
        line.strip() for line in (REPO / "requirements.txt").read_text().splitlines() if "==" in line.split("#")[0]
    ]
    # the jobs run the stages' scripts; Snakemake and its executor plugins run where the workflow runs
    assert sorted(pip) == sorted(pin for pin in requirements if not pin.startswith("snakemake"))


def test_jobs_import_the_library_the_workflow_was_parsed_with(tmp_path):
    from smplxlite.workflow import export_library_path

    folder = export_library_path()
    bare = subprocess.run(  # -S: no site-packages, as in an environment without the project installed
        [sys.executable, "-S", "-c", "import smplxlite, sys; sys.stdout.write(smplxlite.__file__)"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={"PYTHONPATH": os.environ["PYTHONPATH"]},
    )
    assert bare.returncode == 0, bare.stderr
    assert Path(bare.stdout).resolve() == REPO / "src" / "smplxlite" / "__init__.py" and folder == str(REPO / "src")


def test_a_chunks_fingerprint_changes_with_its_own_view_files_and_the_shared_ones_only(tmp_path):
    from smplxlite.workflow import capture_files, chunk_fingerprint

    files = {
        "rig.yaml": "rig",
        "rgb/rgb00/000000.png": "a",
        "rgb/rgb00/000001.png": "b",
        "annots/rgb00/000001_keypoints.json": "{}",
        "background/rgb/rgb00.png": "plate",
        "gt/masks/rgb00/000000.png": "truth",
        "contact_sheet.png": "sheet",
    }
    for name, text in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(text)
    listing = capture_files(tmp_path)
    assert sorted(name for name, _, _ in listing["000001"]) == [
        "annots/rgb00/000001_keypoints.json",
        "rgb/rgb00/000001.png",
    ]
    assert sorted(name for name, _, _ in listing[None]) == ["background/rgb/rgb00.png", "rig.yaml"]
    assert all("gt/" not in name for entries in listing.values() for name, _, _ in entries)
    before = {frame: chunk_fingerprint(listing, [frame]) for frame in (0, 1)}

    def touched(name):
        stat = (tmp_path / name).stat()
        os.utime(tmp_path / name, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10**9))
        return {frame: chunk_fingerprint(capture_files(tmp_path), [frame]) for frame in (0, 1)}

    after = touched("rgb/rgb00/000001.png")
    assert after[0] == before[0] and after[1] != before[1]
    after_plate = touched("background/rgb/rgb00.png")
    assert after_plate[0] != before[0] and after_plate[1] != after[1]
    assert touched("gt/masks/rgb00/000000.png") == after_plate  # the truth is never read by a stage
    assert capture_files(tmp_path / "not_generated_yet") == {} and chunk_fingerprint({}, [0]) == ""


def test_a_generated_captures_fingerprint_counts_only_the_files_rewritten_after_its_job(tmp_path):
    """Snakemake records the fingerprint that it planned with, before a capture generated in the same run exists:
    the generated capture must digest as the missing one does, and a view rewritten after its job must not."""
    from smplxlite.workflow import GENERATED_MARK, capture_files, capture_generated_at, chunk_fingerprint

    capture = tmp_path / "s01" / "greeting"
    assert capture_generated_at(capture) is None
    planned = chunk_fingerprint(capture_files(capture), [0], capture_generated_at(capture))
    for name in ("rig.yaml", "rgb/rgb00/000000.png", "rgb/rgb00/000001.png"):
        (capture / name).parent.mkdir(parents=True, exist_ok=True)
        (capture / name).write_text(name)
    assert capture_generated_at(capture) is None  # given to the workflow: every file counts
    assert chunk_fingerprint(capture_files(capture), [0], capture_generated_at(capture)) != ""
    (capture / GENERATED_MARK).touch()
    generated_at = capture_generated_at(capture)
    for name in ("rig.yaml", "rgb/rgb00/000000.png", "rgb/rgb00/000001.png"):  # written by the job, before its mark
        os.utime(capture / name, ns=(generated_at - 10**9, generated_at - 10**9))
    assert planned == chunk_fingerprint(capture_files(capture), [0], generated_at) == ""
    os.utime(capture / "rgb/rgb00/000001.png", ns=(generated_at + 10**9, generated_at + 10**9))
    assert chunk_fingerprint(capture_files(capture), [0], generated_at) == ""  # another chunk's view
    assert chunk_fingerprint(capture_files(capture), [1], generated_at) != ""
    os.utime(capture / "rig.yaml", ns=(generated_at + 10**9, generated_at + 10**9))
    assert chunk_fingerprint(capture_files(capture), [0], generated_at) != ""
