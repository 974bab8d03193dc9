from smplxlite.avatar import ActionInputs, build_dataset
from smplxlite.body.model import load_body_model
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    actions = [
        ActionInputs(a["action"], a["split"], a["frames"], a["lited"], a["lited_textured"], a["triangulation"],
                     a["body_fit"])
        for a in snakemake.params.actions
    ]
    build_dataset(snakemake.wildcards.subject, actions, load_body_model(snakemake.input.lite_model),
                  snakemake.params.mean_texture_dir, snakemake.params.uv_size, snakemake.output.dataset,
                  alignment_rounds=snakemake.params.alignment_rounds)
