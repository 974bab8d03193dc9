from smplxlite.avatar import AvatarSettings
from smplxlite.avatar.train import train_avatar, training_views
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = AvatarSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed,
                                          device=snakemake.params.device)
    if snakemake.params.supervision:
        settings = settings.for_supervision(snakemake.params.supervision)
    views = training_views(snakemake.params.actions, tuple(snakemake.params.holdout_views))
    train_avatar(snakemake.input.dataset, snakemake.input.lite_model, views, settings, snakemake.output.avatar,
                 snakemake.params.checkpoints, rig_poses_path=snakemake.input.rig)
