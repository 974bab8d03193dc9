# The avatar benchmark in loose clothes (docs/avatar.md, docs/benchmarks.md): the benchmark of config.yaml beside it
# (s02 in all 15 actions, the paper's split, frames 30 and 31) in a world whose shirt and trousers are loose: their
# skinning weights are the body's averaged over 15 cm along each garment (`synthetic.overrides.garment_slack`,
# `smplxlite.synthetic.subjects.garment_weights`), so the cloth moves with the pose by centimetres at the bent joints
# (7 mm RMS, 29 mm at the 99th percentile on these frames) instead of following the bones. It tests what the
# avatar learns of pose-dependent clothing, which the demo's world, whose garments are skinned as the body, barely
# has. Its captures go to resources/captures/loose; the calibration session is the demo's rig's, generated again
# there. `snakemake --configfile config/avatar_benchmark/loose.yaml` runs every stage for it (about 35 minutes on 2
# cores). With `--config captures=config/avatar_benchmark/loose_four_poses.tsv` it takes frames 0 to 3 of each action
# instead, four poses a quarter of the action apart (85 minutes on 2 cores, measured on 2026-12-25).
captures: config/avatar_benchmark/loose_captures.tsv
frames_per_job: 2
synthetic:
  preset: demo
  root: resources/captures/loose
  overrides:
    garment_slack: 0.15
