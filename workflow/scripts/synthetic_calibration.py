from smplxlite.synthetic import SyntheticSettings, generate_calibration
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = SyntheticSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed)
    generate_calibration(settings, snakemake.output.calibration)
