from smplxlite.logs import log_to
from smplxlite.triangulation import TriangulationSettings, triangulate_chunk

with log_to(snakemake.log[0]):
    settings = TriangulationSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed)
    triangulate_chunk(snakemake.input.keypoints2d, snakemake.input.cameras, snakemake.params.frames, settings,
                      snakemake.output.triangulation)
