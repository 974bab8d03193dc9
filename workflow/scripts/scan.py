from smplxlite.recon import ReconSettings, scan_chunk
from smplxlite.workflow import log_to

with log_to(snakemake.log[0]):
    scan_chunk(snakemake.input.depth, snakemake.params.frames, ReconSettings(**snakemake.params.settings), snakemake.output.scans)
