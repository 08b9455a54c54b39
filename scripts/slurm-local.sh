#!/usr/bin/env bash
# A one-machine Slurm cluster (Debian's slurm-wlm and munge) in a folder of its own, for the farm
# tests and for trying `prism farm` without a cluster. Nothing outside DIR is touched: munge gets
# its own key and socket, slurmctld and slurmd their own ports, state and logs.
#
#   scripts/local-slurm.sh start DIR   starts munged, slurmctld and slurmd; prints the SLURM_CONF to export
#   scripts/local-slurm.sh stop DIR    stops them
#
# Runs as root (slurmd starts jobs as their user). Needs slurm-wlm and munge (scripts/install-deps.sh).
set -euo pipefail
cmd="${1:-}" dir="${2:-}"
[[ -n "$cmd" && -n "$dir" ]] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
conf="$dir/slurm.conf"
export SLURM_CONF="$conf"
# munge's and slurmstepd's Unix sockets must have paths under 108 bytes, which a folder deep in a
# build tree exceeds; they go into a short folder of their own, named in $dir/runtime.
runtime_of() { cat "$dir/runtime" 2>/dev/null || true; }

stop() {
  [[ -f "$conf" ]] && scontrol shutdown >/dev/null 2>&1 || true
  local run
  run="$(runtime_of)"
  local pids=("$dir/slurmd.pid" "$dir/slurmctld.pid")
  [[ -n "$run" ]] && pids+=("$run/munged.pid")
  for pid in "${pids[@]}"; do
    [[ -f "$pid" ]] && kill "$(cat "$pid" 2>/dev/null)" 2>/dev/null || true
  done
  sleep 0.5
  for pid in "${pids[@]}"; do
    [[ -f "$pid" ]] && kill -9 "$(cat "$pid" 2>/dev/null)" 2>/dev/null || true
    rm -f "$pid"
  done
  [[ -n "$run" && -d "$run" ]] && rm -rf "$run"
  rm -f "$dir/runtime"
}

# A TCP port nobody listens on, from the ephemeral range.
free_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

if [[ "$cmd" == stop ]]; then
  stop
  exit 0
fi
[[ "$cmd" == start ]] || { echo "usage: $0 start|stop DIR" >&2; exit 2; }
stop
mkdir -p "$dir"/{state,log}
run="$(mktemp -d /tmp/prism-slurm.XXXXXX)"
echo "$run" >"$dir/runtime"
mkdir -p "$run/spool"
chmod 700 "$run"
dd if=/dev/urandom of="$run/munge.key" bs=1024 count=1 status=none
chmod 400 "$run/munge.key"
munged --force --key-file="$run/munge.key" --socket="$run/munge.socket" \
  --pid-file="$run/munged.pid" --log-file="$dir/log/munged.log" --seed-file="$run/seed"

host="$(hostname -s)"
cpus="$(nproc)"
cat >"$conf" <<EOF
# Written by scripts/local-slurm.sh: one node, this machine.
ClusterName=prismlocal
SlurmctldHost=$host
AuthType=auth/munge
AuthInfo=socket=$run/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$(free_port)
SlurmdPort=$(free_port)
StateSaveLocation=$dir/state
SlurmdSpoolDir=$run/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MinJobAge=600
NodeName=$host CPUs=$cpus RealMemory=1000 State=UNKNOWN
PartitionName=local Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -i
slurmd
# Ready when the node takes jobs.
for _ in $(seq 1 100); do
  if sinfo -h -o '%t' 2>/dev/null | grep -qE '^(idle|mix|alloc)'; then
    echo "SLURM_CONF=$conf"
    exit 0
  fi
  sleep 0.2
done
echo "local-slurm.sh: the node did not come up; see $dir/log" >&2
exit 1
