from smplxlite.calib import CalibrationSettings, calibrate_to_files
from smplxlite.workflow import log_to

with log_to(snakemake.log[0]):
    settings = dict(snakemake.params.settings)
    method = settings.pop("method")
    calibrate_to_files(
        snakemake.input.session,
        method,
        CalibrationSettings(**settings),
        snakemake.output.cameras,
        snakemake.output.intri,
        snakemake.output.extri,
        snakemake.output.report,
    )
