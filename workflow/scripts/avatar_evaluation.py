from smplxlite.avatar import AvatarSettings
from smplxlite.avatar.evaluate import EvaluationAction, evaluate_avatar
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = AvatarSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed,
                                          device=snakemake.params.device)
    actions = [EvaluationAction(a["action"], a["split"], a["capture"], a["cameras"], a["segmentation"],
                                a["lited_textured"]) for a in snakemake.params.actions]
    evaluate_avatar(snakemake.input.dataset, snakemake.input.avatar, snakemake.input.lite_model, actions,
                    tuple(snakemake.params.holdout_views), settings,
                    snakemake.output.evaluation)
