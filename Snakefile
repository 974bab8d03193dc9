# SMPLX-Lite pipeline: multi-view capture -> scans, keypoints, body fits, SMPLX-Lite-D fits, avatars.
# Entry point: `make demo` (or `snakemake --profile profiles/local`). Stages and contracts: DESIGN.md.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/body_models.smk"
include: "workflow/rules/synthetic.smk"
include: "workflow/rules/calibration.smk"
include: "workflow/rules/capture.smk"
include: "workflow/rules/scans.smk"
include: "workflow/rules/keypoints.smk"
include: "workflow/rules/fits.smk"
include: "workflow/rules/lited.smk"


rule all:
    default_target: True
    input:
        all_targets(),
