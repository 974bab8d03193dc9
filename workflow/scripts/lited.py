from smplxlite.lited import LitedSettings, lited_chunk
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = LitedSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed)
    lited_chunk(snakemake.input.scan, snakemake.input.body_fit, snakemake.input.lite_model, snakemake.params.frames,
                settings, snakemake.output.lited)
