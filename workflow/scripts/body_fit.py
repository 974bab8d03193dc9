import torch

from smplxlite.fit.body_fit import FitSettings, fit_action
from smplxlite.workflow import log_to

with log_to(snakemake.log[0]):
    torch.set_num_threads(snakemake.threads)
    settings = FitSettings.from_config(snakemake.params.settings, device=snakemake.params.device)
    fit_action(snakemake.input.keypoints3d, snakemake.input.keypoints2d, snakemake.input.cameras,
               snakemake.input.body_model, snakemake.params.frames, settings, snakemake.output.fit)
