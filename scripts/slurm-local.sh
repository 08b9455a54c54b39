#!/usr/bin/env bash
# A one-machine Slurm cluster (Debian's slurm-wlm and munge) in a folder of its own, for the farm
# tests and for trying `prism farm` without a cluster. Nothing outside DIR is touched: munge gets
# its own key and socket, slurmctld and slurmd their own ports (free ones, picked at each start),
# state and logs, so two clusters in two folders run side by side.
#
#   scripts/slurm-local.sh start [DIR] [--owner PID]   starts munged, slurmctld and slurmd; prints the SLURM_CONF to export
#   scripts/slurm-local.sh status [DIR]                whether each daemon runs, and sinfo; exits 1 unless all three do
#   scripts/slurm-local.sh stop [DIR]                  stops them
#
# Without DIR, start makes a temporary folder and remembers it in $PRISM_SLURM_STATE (default
# /tmp/prism-slurm-local.$UID.dir), which status and stop without DIR read; stop then removes the
# folder. With --owner PID the cluster stops itself when process PID ends, so a test that dies
# before its clean-up leaves no daemons behind.
#
# Runs as root (slurmd starts jobs as their user). Needs slurm-wlm and munge (scripts/install-deps.sh).
set -euo pipefail
usage() { echo "usage: $0 start [DIR] [--owner PID] | status [DIR] | stop [DIR]" >&2; exit 2; }
cmd="${1:-}"
shift || true
dir="" owner=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --owner) [[ $# -ge 2 ]] || usage; owner="$2"; shift 2 ;;
    -*) usage ;;
    *) [[ -z "$dir" ]] || usage; dir="$1"; shift ;;
  esac
done
[[ "$cmd" == start || "$cmd" == stop || "$cmd" == status ]] || usage
state="${PRISM_SLURM_STATE:-/tmp/prism-slurm-local.$(id -u).dir}"
temporary=0
if [[ -z "$dir" ]]; then
  if [[ "$cmd" == start ]]; then
    dir="$(mktemp -d /tmp/prism-slurm-local.XXXXXX)"
    echo "$dir" >"$state"
  else
    dir="$(cat "$state" 2>/dev/null || true)"
    [[ -n "$dir" && -d "$dir" ]] || { echo "slurm-local.sh: no DIR given and none remembered in $state" >&2; exit 1; }
  fi
  temporary=1
fi
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
conf="$dir/slurm.conf"
export SLURM_CONF="$conf"
# munge's and slurmstepd's Unix sockets must have paths under 108 bytes, which a folder deep in a
# build tree exceeds; they go into a short folder of their own, named in $dir/runtime.
runtime_of() { cat "$dir/runtime" 2>/dev/null || true; }

stop() {
  # The --owner watcher, unless it is the one stopping (it execs stop, keeping its pid).
  if [[ -f "$dir/watcher.pid" ]]; then
    local w
    w="$(cat "$dir/watcher.pid" 2>/dev/null || true)"
    [[ -n "$w" && "$w" != "$$" ]] && kill "$w" 2>/dev/null || true
    rm -f "$dir/watcher.pid"
  fi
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

# Two TCP ports nobody listens on, from the ephemeral range, held open together so they differ.
# Another cluster's daemons hold theirs, so a second folder's cluster gets other ones.
free_ports() {
  python3 -c 'import socket
s = [socket.socket() for _ in range(2)]
for x in s: x.bind(("127.0.0.1", 0))
print(*(x.getsockname()[1] for x in s))'
}

alive() { [[ -f "$1" ]] && kill -0 "$(cat "$1" 2>/dev/null)" 2>/dev/null; }

status() {
  local run all=0
  run="$(runtime_of)"
  echo "cluster in $dir (SLURM_CONF=$conf)"
  for daemon in munged slurmctld slurmd; do
    local pid="$dir/$daemon.pid"
    [[ "$daemon" == munged ]] && pid="${run:-/nonexistent}/munged.pid"
    if alive "$pid"; then
      echo "$daemon: running (pid $(cat "$pid"))"
    else
      echo "$daemon: not running"
      all=1
    fi
  done
  if [[ -f "$conf" ]]; then
    sinfo 2>&1 || all=1
  else
    echo "sinfo: no $conf (never started here)"
  fi
  return $all
}

if [[ "$cmd" == status ]]; then
  status
  exit $?
fi
if [[ "$cmd" == stop ]]; then
  stop
  if [[ $temporary == 1 ]]; then
    # Only a folder start made itself is removed, and only one that looks like it.
    [[ "$dir" == /tmp/prism-slurm-local.* ]] && rm -rf "$dir"
    rm -f "$state"
  fi
  exit 0
fi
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
read -r ctld_port slurmd_port < <(free_ports)
cpus="$(nproc)"
cat >"$conf" <<EOF
# Written by scripts/slurm-local.sh: one node, this machine.
ClusterName=prismlocal
SlurmctldHost=$host
AuthType=auth/munge
AuthInfo=socket=$run/munge.socket
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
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
    if [[ -n "$owner" ]]; then
      # Detached from the caller's output, so a test reading this script's output is not held open.
      nohup bash -c 'while kill -0 "$1" 2>/dev/null; do sleep 1; done; exec bash "$2" stop "$3"' \
        watcher "$owner" "$0" "$dir" >/dev/null 2>&1 </dev/null &
      echo $! >"$dir/watcher.pid"
    fi
    echo "SLURM_CONF=$conf"
    exit 0
  fi
  sleep 0.2
done
echo "slurm-local.sh: the node did not come up; see $dir/log" >&2
exit 1
