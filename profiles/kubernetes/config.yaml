# Kubernetes profile (documented, not tested here): `snakemake --profile profiles/kubernetes`, started where kubectl
# reaches the cluster. docs/scaling.md says what it needs and how it differs from the SLURM profile.
#
# Needs, beside this project's environment:
#   pip install snakemake-executor-plugin-kubernetes==0.5.1 snakemake-storage-plugin-s3==0.3.6
#   a container image with this repository and its environment (`make venv` inside it), pushed where the cluster
#   pulls from, and an S3-compatible bucket (pods share no file system: every input and output goes through it).
executor: kubernetes
jobs: 100
container-image: "<your-registry>/smplxlite:latest"
default-storage-provider: s3
default-storage-prefix: "s3://smplxlite-runs/run-1"
kubernetes-namespace: "default"
rerun-incomplete: true
keep-going: true
show-failed-logs: true
retries: 2
# the same groups as on SLURM: one pod per group of per-chunk chains, packed to the cores of one node
cores: 16
group-components:
  - capture=10
  - fit=10
set-resources:
  avatar:
    gpu: 1
    gpu_manufacturer: "nvidia"
  avatar_ablation:
    gpu: 1
    gpu_manufacturer: "nvidia"
