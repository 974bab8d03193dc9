from smplxlite.logs import log_to
from smplxlite.stereo import StereoSettings, depth_chunk

with log_to(snakemake.log[0]):
    settings = StereoSettings.from_config(snakemake.params.settings)
    depth_chunk(snakemake.input.capture, snakemake.input.segmentation, snakemake.input.cameras, snakemake.params.frames,
                settings, snakemake.output.stereo)
