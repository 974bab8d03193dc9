# The avatar benchmark (docs/avatar.md, docs/benchmarks.md): one subject of the demo rig, s02, in all 15 actions
# with the paper's split (9 train, 6 test), two frames each one second into the action, so that the CVAE is trained
# on poses of many actions and tested on poses of others. `snakemake --configfile config/avatar_benchmark/config.yaml`
# runs every stage for it (about an hour on 2 cores); the demo's subject s01 is left as it is.
captures: config/avatar_benchmark/captures.tsv
frames_per_job: 2
