from smplxlite.logs import log_to
from smplxlite.texture import TextureSettings, scan_texture_chunk

with log_to(snakemake.log[0]):
    settings = TextureSettings.from_config(snakemake.params.settings, device=snakemake.params.device)
    scan_texture_chunk(snakemake.input.capture, snakemake.input.cameras, snakemake.input.segmentation,
                       snakemake.input.scan, snakemake.params.frames, settings, snakemake.output.scan_textured)
