from smplxlite.body import save_body_model
from smplxlite.body.smplx import convert_smplx
from smplxlite.logs import log_to

with log_to(snakemake.log[0]) as logger:
    model = convert_smplx(
        snakemake.input.smplx,
        regions_path=snakemake.params.regions,
        num_expression=snakemake.params.num_expression,
        hidden_directions=snakemake.params.hidden_directions,
    )
    save_body_model(snakemake.output.model, model)
    logger.info("wrote %s: %s", snakemake.output.model, model.meta)
