from smplxlite.synthetic import SyntheticSettings, generate_capture
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = SyntheticSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed)
    generate_capture(
        settings,
        snakemake.input.body_model,
        snakemake.wildcards.subject,
        snakemake.wildcards.action,
        snakemake.params.frames,
        snakemake.output.capture,
    )
