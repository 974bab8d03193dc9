# SLURM cluster profile: `snakemake --profile profiles/slurm`.
# Needs the executor plugin: pip install snakemake-executor-plugin-slurm (not part of the local environment).
# Jobs run with the conda environments of envs/ (one per rule): `--sdm conda`, or drop that line to use the
# environment that is active on the compute nodes (for example this project's .venv on a shared file system).
executor: slurm
jobs: 200
software-deployment-method: conda
rerun-incomplete: true
show-failed-logs: true
latency-wait: 60
retries: 1
default-resources:
  slurm_partition: "cpu"
  runtime: 60
  mem_mb: 4000
  cpus_per_task: 1
set-resources:
  convert_anny_body_model:
    runtime: 30
    mem_mb: 8000
