from smplxlite.body.anny import AnnyConversionSettings, convert_anny_to_file
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = AnnyConversionSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed)
    convert_anny_to_file(settings, snakemake.output.model, snakemake.output.report)
