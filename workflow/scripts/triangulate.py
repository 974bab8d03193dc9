from smplxlite.keypoints.triangulation import TriangulationSettings, triangulate_chunk
from smplxlite.workflow import config_values, log_to

with log_to(snakemake.log[0]):
    settings = TriangulationSettings(**config_values(snakemake.params.settings), seed=snakemake.params.seed)
    triangulate_chunk(snakemake.input.keypoints, snakemake.input.cameras, snakemake.params.frames, settings,
                      snakemake.output.keypoints3d)
