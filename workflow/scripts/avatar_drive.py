from smplxlite.avatar import AvatarSettings
from smplxlite.avatar.evaluate import drive_avatars
from smplxlite.io.cameras import read_cameras_json, select_cameras
from smplxlite.io.capture import read_capture
from smplxlite.logs import log_to

with log_to(snakemake.log[0]):
    settings = AvatarSettings.from_config(snakemake.params.settings, seed=snakemake.params.seed,
                                          device=snakemake.params.device)
    avatars = {subject: paths for subject, paths in zip(
        snakemake.params.subjects, zip(snakemake.input.datasets, snakemake.input.avatars))}
    # the first RGB camera of the driving capture's rig unless avatar.drive_camera names one
    name = snakemake.params.camera or read_capture(snakemake.params.capture).rig.cameras_with_role("rgb")[0]
    camera, = select_cameras(read_cameras_json(snakemake.input.cameras), [name], snakemake.input.cameras)
    drive_avatars(snakemake.input.driver, snakemake.params.action, avatars, snakemake.input.lite_model, camera,
                  settings, snakemake.output.drive, driver_model_dir=avatars[snakemake.params.driver][1])
