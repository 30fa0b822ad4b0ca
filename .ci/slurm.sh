#!/usr/bin/env bash
# A single-node SLURM cluster on this machine, for the SLURM test (tests/dag/test_slurm.py) and for
# trying config/profiles/slurm by hand: MUNGE and SLURM (Debian's munge and slurm-wlm, which
# environments/install.sh installs as root) with their own key, socket, ports, state and logs under
# one folder, so nothing in /etc is touched and nothing else's daemons are met.
#
#   bash .ci/slurm.sh start DIR    # writes DIR/slurm.conf, starts munged, slurmctld, slurmd; waits
#                                  # until the node is idle; prints what to export: SLURM_CONF, and
#                                  # DIR/bin (the client commands with this config) first on PATH
#   bash .ci/slurm.sh stop DIR     # stops the three daemons it started (their pid files)
#
# The node: this host, DEXDATA_SLURM_CPUS CPUs (default 2), memory as free reports it; one partition.
# Ports DEXDATA_SLURM_PORT (slurmctld, default 16817) and the next one (slurmd). Needs root (slurmd).
set -euo pipefail
cmd="${1:?usage: slurm.sh start|stop DIR}"
dir="$(mkdir -p "${2:?usage: slurm.sh start|stop DIR}" && cd "$2" && pwd)"
port="${DEXDATA_SLURM_PORT:-16817}"
cpus="${DEXDATA_SLURM_CPUS:-2}"
host="$(hostname -s)"

stop() {
  for name in slurmd slurmctld munged; do
    if [ -f "$dir/$name.pid" ]; then
      pid="$(cat "$dir/$name.pid")"
      kill "$pid" 2> /dev/null || true
      for _ in $(seq 50); do kill -0 "$pid" 2> /dev/null || break; sleep 0.1; done
      rm -f "$dir/$name.pid"
    fi
  done
}

if [ "$cmd" = stop ]; then
  stop
  exit 0
fi
[ "$cmd" = start ] || { echo "usage: slurm.sh start|stop DIR" >&2; exit 2; }
for tool in munged mungekey slurmctld slurmd sbatch sinfo; do
  command -v "$tool" > /dev/null || { echo "slurm.sh: $tool not found (apt-get install slurm-wlm munge)" >&2; exit 3; }
done
[ "$(id -u)" = 0 ] || { echo "slurm.sh: slurmd needs root" >&2; exit 3; }

mkdir -p "$dir/munge" "$dir/ctld" "$dir/spool" "$dir/log"
chmod 700 "$dir/munge"
[ -f "$dir/munge/munge.key" ] || mungekey --create --keyfile "$dir/munge/munge.key" 2> /dev/null \
  || dd if=/dev/urandom bs=1 count=1024 of="$dir/munge/munge.key" status=none
chmod 400 "$dir/munge/munge.key"
munged --force --key-file "$dir/munge/munge.key" --socket "$dir/munge/munge.socket" \
  --pid-file "$dir/munged.pid" --log-file "$dir/log/munged.log" --seed-file "$dir/munge/munge.seed"

mem_mb="$(awk '/MemTotal/ {print int($2 / 1024 * 0.9)}' /proc/meminfo)"
cat > "$dir/slurm.conf" << CONF
ClusterName=dexdata
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$dir/munge/munge.socket
StateSaveLocation=$dir/ctld
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
# finished jobs stay known to slurmctld an hour: sacct (no slurmdbd) asks it for their state
MinJobAge=3600
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF="$dir/slurm.conf"
slurmctld
slurmd
# the client commands with this cluster's config: Snakemake's SLURM job step drops every SLURM_*
# variable (SLURM_CONF too) before its srun, so a job finds the config through PATH, which it keeps
# (a real cluster has it at /etc/slurm/slurm.conf)
mkdir -p "$dir/bin"
for tool in srun sbatch squeue scancel sinfo scontrol sacct; do
  printf '#!/bin/sh\nSLURM_CONF=%s exec %s "$@"\n' "$dir/slurm.conf" "$(command -v "$tool")" > "$dir/bin/$tool"
  chmod +x "$dir/bin/$tool"
done
alive() { [ -f "$dir/$1.pid" ] && kill -0 "$(cat "$dir/$1.pid")" 2> /dev/null; }
for i in $(seq 60); do
  state="$(timeout 5 sinfo -h -N -o %t 2> /dev/null || true)"
  [ "$state" = idle ] && break
  # a daemon that exited (a bad slurm.conf: its log says why) ends the wait at once
  if [ "$i" -gt 4 ] && ! { alive slurmctld && alive slurmd; }; then state="${state:-down}"; break; fi
  sleep 0.5
done
if [ "$state" != idle ]; then
  echo "slurm.sh: the node did not come up (state ${state:-unknown}); logs in $dir/log" >&2
  tail -n 5 "$dir/log/slurmctld.log" "$dir/log/slurmd.log" >&2 || true
  stop
  exit 1
fi
echo "export SLURM_CONF=$dir/slurm.conf PATH=$dir/bin:\$PATH"
