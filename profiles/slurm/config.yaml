# SLURM cluster profile: `snakemake --profile profiles/slurm`, started on a login node in this project's environment
# (the .venv of `make venv`, which holds the executor plugin) on a file system that the compute nodes share.
# Tested on a single-node SLURM in the test suite (tests/test_slurm.py, .ci/slurm.sh). docs/scaling.md explains
# the requests, the groups and the costs at the paper's scale.
#
# Each rule asks for its measured memory and time (workflow/resources.tsv, written by benchmarks/resources.py; run
# it after a pilot run on your own nodes) and for cpus_per_task = its threads. A retried job asks for attempt x that.
# Software: jobs use the environment the workflow is started from. To deploy envs/smplxlite.yaml per job instead,
# add `--sdm conda` (the jobs import this project's library from the same folder the workflow was parsed with).
executor: slurm
jobs: 100
rerun-incomplete: true
keep-going: true
show-failed-logs: true
printshellcmds: true
latency-wait: 60
retries: 2
# The cores of one compute node: a group job is packed to fit them (SLURM leaves a job that asks for more CPUs than
# any node has pending forever). Set it to your nodes'. (A `resources: mem_mb=...` here would cap the memory of all
# running jobs together, not of one node.)
cores: 16
# per-chunk jobs of a few minutes run as one submission per group of chains (rule `group:` in workflow/rules)
group-components:
  - capture=10
  - fit=10
default-resources:
  slurm_partition: "cpu"
set-resources:
  # avatar training takes the GPU its job is given (device: auto picks CUDA when the job sees one)
  avatar:
    slurm_partition: "gpu"
    gpu: 1
  avatar_ablation:
    slurm_partition: "gpu"
    gpu: 1
