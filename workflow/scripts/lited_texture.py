from smplxlite.logs import log_to
from smplxlite.texture import TextureSettings, lited_texture_chunk

with log_to(snakemake.log[0]):
    settings = TextureSettings.from_config(snakemake.params.settings, device=snakemake.params.device)
    lited_texture_chunk(snakemake.input.capture, snakemake.input.cameras, snakemake.input.segmentation,
                        snakemake.input.lited, snakemake.params.frames, settings, snakemake.output.lited_textured)
