#!/usr/bin/env bash
# Installs what the test suite needs beyond the Python environment, or says what to install: Debian's chromium (the
# report is opened in a headless browser, tests/test_report.py) and SLURM with munge (a single-node SLURM runs the
# tiny configuration, tests/test_slurm.py and .ci/slurm.sh). The tests that need them fail with the reason where
# they are missing; they are not skipped.
set -euo pipefail
missing=()
command -v chromium >/dev/null || missing+=(chromium)
command -v slurmctld >/dev/null || missing+=(slurmctld)
command -v slurmd >/dev/null || missing+=(slurmd)
command -v sbatch >/dev/null || missing+=(slurm-client)
command -v munged >/dev/null || missing+=(munge)
[ ${#missing[@]} -eq 0 ] && exit 0
echo "test tools missing: ${missing[*]}"
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
	apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
	echo "installed: ${missing[*]}"
elif command -v sudo >/dev/null && command -v apt-get >/dev/null && sudo -n true 2>/dev/null; then
	sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
	echo "installed: ${missing[*]}"
else
	echo "warning: install them for the report and SLURM tests, for example: sudo apt-get install ${missing[*]}" >&2
fi
