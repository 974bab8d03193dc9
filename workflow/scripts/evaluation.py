from smplxlite.evaluation import evaluate_action
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    evaluate_action(snakemake.input.capture, snakemake.input.cameras, snakemake.input.segmentation,
                    snakemake.input.scan_textured, snakemake.input.lited_textured, snakemake.params.frames,
                    tuple(snakemake.params.holdout_views), snakemake.output.evaluation)
