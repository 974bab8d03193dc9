from smplxlite.logs import log_to
from smplxlite.segmentation import SegmentationSettings, segment_chunk

with log_to(snakemake.log[0]):
    settings = SegmentationSettings.from_config(snakemake.params.settings)
    segment_chunk(snakemake.input.capture, snakemake.params.frames, settings, snakemake.output.segmentation)
