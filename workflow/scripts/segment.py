from smplxlite.segment import SegmentationSettings, segment_chunk
from smplxlite.workflow import config_values, log_to

with log_to(snakemake.log[0]):
    settings = SegmentationSettings(**config_values(snakemake.params.settings))
    segment_chunk(snakemake.input.capture, snakemake.params.frames, settings, snakemake.output.masks)
