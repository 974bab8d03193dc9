from smplxlite.body.lite import LiteSettings, lite_model_to_file
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = LiteSettings.from_config(snakemake.params.settings)
    lite_model_to_file(snakemake.input.model, settings, snakemake.output.model, snakemake.output.report)
