from smplxlite.stereo import StereoSettings, depth_chunk
from smplxlite.workflow import config_values, log_to

with log_to(snakemake.log[0]):
    settings = StereoSettings(**config_values(snakemake.params.settings))
    depth_chunk(
        snakemake.input.capture,
        snakemake.input.masks,
        snakemake.input.cameras,
        snakemake.params.frames,
        settings,
        snakemake.output.depth,
    )
