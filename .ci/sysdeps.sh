#!/usr/bin/env bash
# Installs the system packages the project needs and pip cannot install, or says what to install:
#   .ci/sysdeps.sh          the libraries the wheels link against but do not ship (libusb-1.0 for open3d); stops with
#                           the command to run where it cannot install them
#   .ci/sysdeps.sh --test   also what the tests use beyond the environment: Debian's chromium (the report is opened
#                           in a headless browser) and SLURM with munge (a single-node SLURM runs the tiny
#                           configuration, .ci/slurm.sh); where those cannot be installed it warns, and the tests
#                           that need them fail with the reason
set -euo pipefail
libraries=()
ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so.0' || libraries+=(libusb-1.0-0)
tools=()
if [ "${1:-}" = "--test" ]; then
	for program_package in chromium:chromium slurmctld:slurmctld slurmd:slurmd sbatch:slurm-client munged:munge; do
		command -v "${program_package%%:*}" >/dev/null || tools+=("${program_package#*:}")
	done
fi
missing=("${libraries[@]}" "${tools[@]}")
[ ${#missing[@]} -eq 0 ] && exit 0
echo "system packages missing: ${missing[*]}"
if [ "$(id -u)" -eq 0 ] && command -v apt-get >/dev/null; then
	apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
	echo "installed: ${missing[*]}"
elif command -v sudo >/dev/null && command -v apt-get >/dev/null && sudo -n true 2>/dev/null; then
	sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
	echo "installed: ${missing[*]}"
elif [ ${#libraries[@]} -gt 0 ]; then
	echo "error: install them with your package manager, for example: sudo apt-get install ${missing[*]}" >&2
	echo "       (on macOS: brew install libusb)" >&2
	exit 1
else
	echo "warning: the report and SLURM tests need them: sudo apt-get install ${missing[*]}" >&2
fi
