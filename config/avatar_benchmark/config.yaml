# The avatar benchmark (docs/avatar.md, docs/benchmarks.md): one subject of the demo rig, s02, in all 15 actions
# with the paper's split (9 train, 6 test), two frames each one second into the action, so that the CVAE is trained
# on poses of many actions and tested on poses of others. `snakemake --configfile config/avatar_benchmark/config.yaml`
# runs every stage for it (about an hour on 2 cores); the demo's subject s01 is left as it is.
captures: config/avatar_benchmark/captures.tsv
frames_per_job: 2
# A shape per action, as the benchmark's figures in docs/benchmarks.md were measured; without these two lines s02's
# nine training actions give every fit the subject's shape (body_fit.subject_shape auto, docs/body_fit.md).
body_fit:
  subject_shape: false
