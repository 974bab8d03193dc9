from smplxlite.logs import log_to
from smplxlite.scan import ScanSettings, scan_chunk

with log_to(snakemake.log[0]):
    settings = ScanSettings.from_config(snakemake.params.settings)
    scan_chunk(snakemake.input.stereo, snakemake.params.frames, settings, snakemake.output.scan)
