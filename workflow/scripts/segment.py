from smplxlite.segment import SegmentationSettings, segment_chunk
from smplxlite.workflow import log_to

with log_to(snakemake.log[0]):
    settings = SegmentationSettings(**{key: tuple(value) if isinstance(value, list) else value for key, value in snakemake.params.settings.items()})
    segment_chunk(snakemake.input.capture, snakemake.params.frames, settings, snakemake.output.masks)
