from smplxlite.avatar import AvatarSettings
from smplxlite.avatar.rig import fit_rig_poses
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = AvatarSettings.from_config(snakemake.params.settings, device=snakemake.params.device)
    fit_rig_poses(snakemake.input.dataset, snakemake.input.lite_model, settings, snakemake.output.poses)
