from smplxlite.keypoints2d import Keypoints2dSettings, detect_chunk
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = Keypoints2dSettings.from_config(snakemake.params.settings)
    detect_chunk(snakemake.input.capture, None, snakemake.params.frames, settings, snakemake.output.keypoints2d)
