from smplxlite.io.capture import check_capture_to_file
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    check_capture_to_file(snakemake.input.capture, snakemake.params.frames, snakemake.output.report, snakemake.params.decode)
