"""Incremental reruns of the tiny run: what Snakemake plans after a parameter changes, a capture row is added, an
output is deleted or an input image is rewritten. Each test works on a copy of the tiny run (its .snakemake metadata
and file times included) and reads the jobs of a dry run."""

from __future__ import annotations

import os
import re
import shutil
from collections import Counter
from pathlib import Path

import pytest
import yaml

from tests.workflow_runs import snakemake

TINY = "--configfile=config/tiny/config.yaml"
# what follows any change to a subject's data: its avatar, the run's tables and the run summary
AVATAR_AND_TABLES = {"avatar_dataset", "avatar_rig", "avatar", "avatar_evaluation", "avatar_tables", "avatar_drive"}
RUN = {"dataset_evaluation", "run_summary", "all"}


@pytest.fixture
def run_copy(tiny_run, tmp_path):
    copy = tmp_path / "run"
    shutil.copytree(tiny_run, copy, symlinks=True)
    return copy


def planned_jobs(workdir: Path, *args: str) -> list[tuple[str, dict]]:
    """(rule, wildcards) of every job that a dry run plans."""
    output = snakemake(workdir, "-n", *args).stdout
    jobs = []
    # jobs of a group (workflow/rules: `group:`) are listed indented under their group
    for block in re.split(r"\n(?=\s*(?:local)?rule \w+:)", output):
        rule = re.match(r"\s*(?:local)?rule (\w+):", block)
        if rule is None:
            continue
        wildcards = re.search(r"^\s+wildcards: (.+)$", block, flags=re.MULTILINE)
        pairs = [item.split("=", 1) for item in wildcards.group(1).split(", ")] if wildcards else []
        jobs.append((rule.group(1), dict(pairs)))
    return jobs


def rules_of(jobs) -> Counter:
    return Counter(rule for rule, _ in jobs)


def once(rules) -> Counter:
    return Counter(dict.fromkeys(rules, 1))


def actions_of(jobs) -> set[str]:
    return {wildcards["action"] for _, wildcards in jobs if "action" in wildcards}


def planned_with_lited(run_copy: Path, lited: dict, sort_keys: bool) -> list[tuple[str, dict]]:
    """The jobs that a dry run plans with the tiny config's `lited` section set to `lited`, its keys sorted or not."""
    config = yaml.safe_load((run_copy / "config" / "tiny" / "config.yaml").read_text())
    config["lited"] = lited
    changed = run_copy / "config" / "changed.yaml"
    changed.write_text(yaml.safe_dump(config, sort_keys=sort_keys))
    return planned_jobs(run_copy, f"--configfile={changed}")


@pytest.mark.slow
def test_a_changed_parameter_reruns_its_stage_and_what_depends_on_it(run_copy):
    jobs = planned_with_lited(run_copy, {"weight_smooth": 20.0}, sort_keys=False)
    assert rules_of(jobs) == once(AVATAR_AND_TABLES | RUN | {"mean_texture"}) + Counter(
        {"lited": 2, "lited_texture": 2, "evaluation": 2}
    )


@pytest.mark.slow
def test_the_subjects_shape_turned_on_fits_it_and_refits_every_action_with_it(run_copy):
    config = yaml.safe_load((run_copy / "config" / "tiny" / "config.yaml").read_text())
    config.setdefault("body_fit", {})["subject_shape"] = True
    changed = run_copy / "config" / "changed.yaml"
    changed.write_text(yaml.safe_dump(config))
    jobs = planned_jobs(run_copy, f"--configfile={changed}")
    # one shape job for the subject, from its training action; both actions' fits then hold it
    assert [wildcards for rule, wildcards in jobs if rule == "body_shape"] == [{"subject": "s01"}]
    refit = Counter({"body_fit": 2, "lited": 2, "lited_texture": 2, "evaluation": 2})
    assert rules_of(jobs) == once({"body_shape", "mean_texture"} | AVATAR_AND_TABLES | RUN) + refit


@pytest.mark.slow
def test_a_training_setting_retrains_the_avatar_without_fitting_its_rig_again(run_copy):
    config = yaml.safe_load((run_copy / "config" / "tiny" / "config.yaml").read_text())
    changed = run_copy / "config" / "changed.yaml"
    trained = {"avatar", "avatar_evaluation", "avatar_tables", "avatar_drive", "run_summary", "all"}
    config["avatar"]["epochs"] = 6
    changed.write_text(yaml.safe_dump(config))
    assert rules_of(planned_jobs(run_copy, f"--configfile={changed}")) == once(trained)
    # a setting of the rig's pose fit fits the poses again, and trains on them
    config["avatar"]["epochs"] = 5
    config["avatar"]["clothed_pose_rounds"] = 1
    changed.write_text(yaml.safe_dump(config))
    assert rules_of(planned_jobs(run_copy, f"--configfile={changed}")) == once(trained | {"avatar_rig"})


@pytest.mark.slow
def test_the_same_settings_in_another_key_order_rerun_nothing(run_copy):
    # a default that the schema fills in at the end of its section written out first, and every key sorted
    assert planned_with_lited(run_copy, {"weight_smooth": 10.0}, sort_keys=True) == []


@pytest.mark.slow
def test_a_new_capture_row_runs_only_its_jobs(run_copy):
    sheet = run_copy / "config" / "tiny" / "captures.tsv"
    with sheet.open("a") as rows:
        rows.write("s01\tposing\tresources/captures/tiny/s01/posing\tresources/captures/tiny/calibration\t0\t2\ttest\n")
    jobs = planned_jobs(run_copy, TINY)
    per_action = {"synthetic_capture", "capture_check", "segmentation", "stereo", "scan", "scan_texture"}
    per_action |= {"keypoints2d", "triangulation", "body_fit", "lited", "lited_texture", "evaluation"}
    # a test action: the mean texture, over the training actions, stays
    assert rules_of(jobs) == once(per_action | AVATAR_AND_TABLES | RUN)
    assert actions_of(jobs) == {"posing"}


@pytest.mark.slow
def test_a_second_training_action_gives_the_subject_its_shape_and_refits_every_action(run_copy):
    # body_fit.subject_shape auto: the tiny subject's one training action keeps a shape per action; a second one
    # makes the mean of the two actions' shapes, which every action's fit then holds
    sheet = run_copy / "config" / "tiny" / "captures.tsv"
    with sheet.open("a") as rows:
        rows.write(
            "s01\tposing\tresources/captures/tiny/s01/posing\tresources/captures/tiny/calibration\t0\t2\ttrain\n"
        )
    jobs = planned_jobs(run_copy, TINY)
    assert [wildcards for rule, wildcards in jobs if rule == "body_shape"] == [{"subject": "s01"}]
    fitted = {wildcards["action"] for rule, wildcards in jobs if rule == "body_fit"}
    assert fitted == {"greeting", "walking", "posing"}
    assert rules_of(jobs)["lited"] == 3


@pytest.mark.slow
def test_a_deleted_output_reruns_its_job_and_what_depends_on_it(run_copy):
    shutil.rmtree(run_copy / "results" / "s01" / "walking" / "triangulation" / "000000")
    jobs = planned_jobs(run_copy, TINY)
    chain = {"triangulation", "body_fit", "lited", "lited_texture", "evaluation"}
    assert rules_of(jobs) == once(chain | AVATAR_AND_TABLES | RUN)
    assert actions_of(jobs) == {"walking"}


@pytest.mark.slow
def test_a_rewritten_input_image_reruns_its_chunks_chain(run_copy):
    image = run_copy / "resources" / "captures" / "tiny" / "s01" / "greeting" / "rgb" / "rgb00" / "000001.png"
    os.utime(image)  # rewritten now, after the job that generated the capture
    jobs = planned_jobs(run_copy, TINY)
    chain = {"capture_check", "segmentation", "stereo", "scan", "scan_texture", "keypoints2d", "triangulation"}
    chain |= {"body_fit", "lited", "lited_texture", "evaluation", "mean_texture"}
    assert rules_of(jobs) == once(chain | AVATAR_AND_TABLES | RUN)
    assert actions_of(jobs) == {"greeting"}


@pytest.mark.slow
def test_a_capture_generated_in_the_run_of_its_checks_leaves_nothing_to_rerun(run_copy):
    """A run that generates a capture plans its checks before the capture exists, and Snakemake records their
    parameters as planned: the next run must find them unchanged, not rerun every chunk of the capture. Here the
    greeting capture is deleted and the checks' own setting changed, so that the run checks both actions again and
    generates greeting's capture first."""
    capture = run_copy / "resources" / "captures" / "tiny" / "s01" / "greeting"
    shutil.rmtree(capture)
    assert planned_jobs(run_copy, TINY) == []  # a deleted intermediate alone reruns nothing
    config = yaml.safe_load((run_copy / "config" / "tiny" / "config.yaml").read_text())
    config["capture_check"] = {**config.get("capture_check", {}), "decode": True}
    changed = run_copy / "config" / "changed.yaml"
    changed.write_text(yaml.safe_dump(config))
    until = (f"--configfile={changed}", "--until", "capture_check")
    assert rules_of(planned_jobs(run_copy, *until)) == Counter(synthetic_capture=1, capture_check=2)
    snakemake(run_copy, *until)
    assert (capture / "rig.yaml").is_file()
    assert planned_jobs(run_copy, *until) == []
