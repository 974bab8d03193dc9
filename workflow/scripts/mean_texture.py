from pathlib import Path

from smplxlite.logs import log_to
from smplxlite.texture import mean_texture

with log_to(snakemake.log[0]):
    mean_texture(snakemake.input.lited_textured, Path(snakemake.output.mean_texture).parent)
