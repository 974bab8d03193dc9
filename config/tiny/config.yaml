# The CI-sized synthetic capture: one subject, two actions of three frames, the tiny rig (4 RGB cameras and 2 IR
# stereo pairs at 400 x 300). `snakemake --configfile config/tiny/config.yaml` runs the whole pipeline in seconds.
captures: config/tiny/captures.tsv
frames_per_job: 3
synthetic:
  preset: tiny
  root: resources/captures/tiny
  # The easy detector of config/detectors/easy.yaml (the same keys; tests/test_settings.py checks it): with 4 RGB
  # cameras on a 120 degree arc, two views that agree are no evidence against a detector that guesses hidden
  # keypoints (the default one), and no stage can tell its guesses from sightings. Measured on this run with the
  # default detector: triangulated body keypoints 24 to 69 mm from the detector's own per frame, the fit's joints 14
  # to 44 mm. The sweep (docs/benchmarks.md) measures the default detector on the demo rig's 10 RGB cameras.
  detector:
    occluded_detected: 0.1
    occluded_error: 0.0
    confidence_visible: [8.0, 2.0]
    confidence_occluded: [2.0, 6.0]
    limb_swap: 0.0
    bias: 0.0
    bias_detail: 0.0
# 4 RGB cameras on a 120 degree arc: a keypoint is often seen by 2 views only, so 2 agreeing views make a point
triangulation:
  min_inliers: 2
# 4 RGB cameras: one held out of the textures (scored only)
texture:
  holdout_views: [rgb02]
# the appendix's 5 epochs (3 frames x 3 cameras each), the default, written out
avatar:
  epochs: 5
