from smplxlite.keypoints import KeypointSettings, detect_chunk
from smplxlite.workflow import log_to

with log_to(snakemake.log[0]):
    settings = KeypointSettings.from_config(snakemake.params.settings)
    detect_chunk(snakemake.input.capture, None, snakemake.params.frames, settings, snakemake.output.keypoints)
