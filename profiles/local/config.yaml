# Workstation profile: `snakemake --profile profiles/local` (what `make demo` runs).
cores: all
printshellcmds: true
keep-going: false
rerun-incomplete: true
show-failed-logs: true
latency-wait: 5
default-resources:
  mem_mb: 2000
