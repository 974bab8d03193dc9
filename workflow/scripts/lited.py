from smplxlite.fit.lited import LiteDSettings, lited_chunk
from smplxlite.workflow import config_values, log_to

with log_to(snakemake.log[0]):
    settings = LiteDSettings(**config_values(snakemake.params.settings), seed=snakemake.params.seed)
    lited_chunk(snakemake.input.scans, snakemake.input.body_fit, snakemake.input.lite_model, snakemake.params.frames,
                settings, snakemake.output.lited)
