import torch

from smplxlite.body_fit import BodyFitSettings, fit_subject_shape
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    torch.set_num_threads(snakemake.threads)
    settings = BodyFitSettings.from_config(snakemake.params.settings, device=snakemake.params.device)
    fit_subject_shape(snakemake.input.triangulation, snakemake.input.body_model, settings, snakemake.output.shape,
                      keypoints2d_dirs=snakemake.input.keypoints2d, cameras_paths=snakemake.params.calibrations)
