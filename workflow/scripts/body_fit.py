import torch

from smplxlite.body_fit import BodyFitSettings, fit_action
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    torch.set_num_threads(snakemake.threads)
    settings = BodyFitSettings.from_config(snakemake.params.settings, device=snakemake.params.device)
    fit_action(snakemake.input.triangulation, snakemake.input.keypoints2d, snakemake.input.cameras,
               snakemake.input.body_model, snakemake.params.frames, settings, snakemake.output.body_fit,
               subject_shape=snakemake.input.get("subject_shape") or None)
