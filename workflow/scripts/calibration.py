from smplxlite.calibration import CalibrationSettings, calibrate_to_files
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    calibrate_to_files(snakemake.input.session, CalibrationSettings.from_config(snakemake.params.settings),
                       snakemake.output.cameras, snakemake.output.intri, snakemake.output.extri, snakemake.output.report)
