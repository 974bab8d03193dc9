# Paper scale: the rig of the SMPLX-Lite paper (24 standard + 8 telephoto RGB cameras, 24 IR stereo pairs with
# projectors) and 5 subjects x 15 actions x 200 frames, generated synthetically. Used for dry runs that measure the
# job graph (`snakemake -n --configfile config/paper/config.yaml`); rendering it takes hours on a cluster.
captures: config/paper/captures.tsv
frames_per_job: 20
synthetic:
  preset: paper
  root: resources/captures/paper
