from smplxlite.stereo import StereoSettings, depth_chunk
from smplxlite.workflow import log_to

with log_to(snakemake.log[0]):
    settings = StereoSettings(**{key: tuple(value) if isinstance(value, list) else value for key, value in snakemake.params.settings.items()})
    depth_chunk(
        snakemake.input.capture,
        snakemake.input.masks,
        snakemake.input.cameras,
        snakemake.params.frames,
        settings,
        snakemake.output.depth,
    )
