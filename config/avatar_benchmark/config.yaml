# The avatar benchmark (docs/avatar.md, docs/benchmarks.md): one subject of the demo rig, s02, in all 15 actions
# with the paper's split (9 train, 6 test), two frames each one second into the action, so that the CVAE is trained
# on poses of many actions and tested on poses of others. `snakemake --configfile config/avatar_benchmark/config.yaml`
# runs every stage for it (about an hour on 2 cores); the demo's subject s01 is left as it is.
captures: config/avatar_benchmark/captures.tsv
frames_per_job: 2
# the appendix's 5 epochs (720 steps): with every frame on the subject's one body, 20 epochs fitted the 18 training
# frames past what carries to the test actions (test PSNR 17.75 against 18.13 dB, CD 7.19 against 6.25 mm)
avatar:
  epochs: 5
