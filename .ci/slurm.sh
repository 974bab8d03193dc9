#!/usr/bin/env bash
# Starts a single-node SLURM on this machine for the SLURM test (tests/test_slurm.py): munge, slurmctld and slurmd
# started directly (no systemd); partitions `cpu` and `gpu` hold this machine with all its cores, most of its memory
# and one stand-in GPU. Needs root and Debian's slurmctld, slurmd and munge (.ci/sysdeps.sh --test installs them).
# Safe to run twice: a SLURM that already answers is left as it is; `--restart` rewrites the configuration and
# restarts the daemons. Prints the reason and exits non-zero when SLURM cannot be started.
set -euo pipefail

die() {
	echo "slurm.sh: $*" >&2
	exit 1
}

if [ "${1:-}" != "--restart" ] && sinfo --noheader --states=idle,mix,alloc -o %N 2>/dev/null | grep -q .; then
	echo "slurm.sh: SLURM already answers: $(sinfo --noheader -o '%P %D %T' | tr '\n' ' ')"
	exit 0
fi

[ "$(id -u)" = 0 ] || die "needs root to start slurmctld, slurmd and munged"
for program in slurmctld slurmd sbatch munged; do
	command -v "$program" >/dev/null || die "$program not found: run .ci/sysdeps.sh --test (installs slurmctld, slurmd, slurm-client, munge)"
done

node=$(hostname -s)
cpus=$(nproc)
# slurmd refuses a node that claims more memory than it has; keep 1 GiB for the system
memory_mb=$(($(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo) - 1024))

mkdir -p /etc/munge /run/munge /var/lib/munge /var/log/munge /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
if [ ! -s /etc/munge/munge.key ]; then
	dd if=/dev/urandom of=/etc/munge/munge.key bs=1 count=1024 status=none
fi
chown -R munge:munge /etc/munge /run/munge /var/lib/munge /var/log/munge 2>/dev/null || true
chmod 0400 /etc/munge/munge.key
if ! munge -n 2>/dev/null | unmunge >/dev/null 2>&1; then
	runuser -u munge -- munged --force || munged --force || die "munged did not start"
	sleep 1
fi
munge -n | unmunge >/dev/null || die "munge does not authenticate (munged not running?)"

# MinJobAge keeps finished jobs visible to squeue long enough for Snakemake's status checks (there is no slurmdbd, so
# sacct has no records); ReturnToService=2 brings the node back after a restart of slurmd.
cat >/etc/slurm/slurm.conf <<EOF
ClusterName=local
SlurmctldHost=$node
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MpiDefault=none
ReturnToService=2
MinJobAge=600
DefMemPerCPU=1000
SlurmctldTimeout=30
SlurmdTimeout=30
GresTypes=gpu
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$memory_mb Gres=gpu:1 State=UNKNOWN
PartitionName=cpu Nodes=$node Default=YES MaxTime=INFINITE State=UP
PartitionName=gpu Nodes=$node MaxTime=INFINITE State=UP
EOF
# One stand-in GPU, so that the profile's GPU request for avatar training is scheduled as on a real cluster: SLURM
# hands it out (CUDA_VISIBLE_DEVICES), and the job, which sees no CUDA device, trains on the CPU (device: auto).
cat >/etc/slurm/gres.conf <<EOF
NodeName=$node Name=gpu File=/dev/null
EOF

pkill -x slurmctld 2>/dev/null || true
pkill -x slurmd 2>/dev/null || true
sleep 1
slurmctld -c || die "slurmctld did not start (see /var/log/slurm/slurmctld.log)"
slurmd || die "slurmd did not start (see /var/log/slurm/slurmd.log)"

for _ in $(seq 30); do
	if sinfo --noheader --states=idle -o %N 2>/dev/null | grep -q .; then
		echo "slurm.sh: SLURM up: partition cpu, node $node, $cpus CPUs, $memory_mb MB"
		exit 0
	fi
	scontrol update nodename="$node" state=resume 2>/dev/null || true
	sleep 1
done
sinfo -N -l >&2 || true
tail -20 /var/log/slurm/slurmctld.log /var/log/slurm/slurmd.log >&2 || true
die "the node did not become idle within 30 s"
