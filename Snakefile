# SMPLX-Lite pipeline: multi-view capture -> scans, keypoints, body fits, SMPLX-Lite-D fits, avatars.
# Entry point: `make demo` (or `snakemake --profile profiles/local`). Stages, layers and file contracts:
# docs/architecture.md. Each stage is one rule file, named like its rule, script, module, config key and doc.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/body_model.smk"  # the body model file (docs/body_models.md)
include: "workflow/rules/synthetic.smk"  # 0 synthetic capture
include: "workflow/rules/calibration.smk"  # 1 calibration
include: "workflow/rules/capture_check.smk"  # input check of every capture
include: "workflow/rules/segmentation.smk"  # 2 segmentation
include: "workflow/rules/stereo.smk"  # 3 IR stereo depth
include: "workflow/rules/scan.smk"  # 4 scan
include: "workflow/rules/texture.smk"  # 5 scan texture, 11 Lite-D texture
include: "workflow/rules/keypoints2d.smk"  # 6 2D keypoints
include: "workflow/rules/triangulation.smk"  # 7 3D keypoints
include: "workflow/rules/body_fit.smk"  # 8 body fit
include: "workflow/rules/lite.smk"  # 9 Lite model transfer
include: "workflow/rules/lited.smk"  # 10 Lite-D fit
include: "workflow/rules/evaluation.smk"  # 12 dataset evaluation
include: "workflow/rules/avatar.smk"  # 13 avatar
include: "workflow/rules/report.smk"  # 14 run summary and report


# a read-only or full results folder stops the run here, named, rather than in Snakemake's preparation of a job
onstart:
    check_writable("results", "logs")


# seconds of table writing: on a cluster they run where the workflow runs, not as jobs
localrules:
    all,
    dataset_evaluation,
    avatar_tables,
    run_summary,


rule all:
    default_target: True
    input:
        # the targets themselves, not only through the summary: a deleted one is then regenerated
        all_targets(),
        "results/report/summary.txt",
