# The CI-sized synthetic capture: one subject, two actions of three frames, the tiny rig (4 RGB cameras and 2 IR
# stereo pairs at 400 x 300). `snakemake --configfile config/tiny/config.yaml` runs the whole pipeline in seconds.
captures: config/tiny/captures.tsv
frames_per_job: 3
synthetic:
  preset: tiny
  root: resources/captures/tiny
# 4 RGB cameras on a 120 degree arc: a keypoint is often seen by 2 views only, so 2 agreeing views make a point
triangulation:
  min_inliers: 2
# 4 RGB cameras: one held out of the textures (scored only)
texture:
  holdout_views: [rgb02]
# the appendix's 5 epochs (3 frames x 3 cameras each): the demo's 20 are for its 4 frames of one action
avatar:
  epochs: 5
