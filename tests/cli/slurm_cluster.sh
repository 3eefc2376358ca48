#!/usr/bin/env bash
# A throw-away one-node Slurm cluster on this machine, for tests and for trying the Slurm rules
# (docs/experiments.md): munged, slurmctld and slurmd from Debian's munge and slurm-wlm packages
# (slurmctld, slurmd, slurm-client), with every file (key, socket, config, state, spool, logs, pids)
# in one folder and ports of their own, so nothing of a system installation is used or touched.
# Needs root (munged runs as the munge user, slurmd as root).
#
#   bash tests/cli/slurm_cluster.sh start DIR    starts it; prints `export SLURM_CONF=DIR/slurm.conf`
#   bash tests/cli/slurm_cluster.sh stop DIR     stops the daemons (their pid files) and waits for them
#
# Sourced, it defines slurm_cluster_start DIR / slurm_cluster_stop DIR / slurm_cluster_missing.

# Prints why a cluster cannot be started here, or nothing when it can.
slurm_cluster_missing() {
  [ "$(id -u)" -eq 0 ] || { echo "not root (munged must run as the munge user, slurmd as root)"; return; }
  local p
  for p in munged slurmctld slurmd srun sbatch sinfo; do
    command -v "$p" >/dev/null 2>&1 || [ -x "/usr/sbin/$p" ] ||
      { echo "$p not installed (Debian packages munge slurmctld slurmd slurm-client)"; return; }
  done
  id munge >/dev/null 2>&1 || echo "no munge user (Debian package munge)"
}

# A free TCP port on the loopback interface.
slurm_cluster_port() {
  python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'
}

slurm_cluster_start() {
  local dir=${1:?folder} why
  why=$(slurm_cluster_missing)
  [ -z "$why" ] || { echo "slurm_cluster: cannot start: $why" >&2; return 1; }
  export PATH="$PATH:/usr/sbin"
  mkdir -p "$dir" && dir=$(cd "$dir" && pwd) || return 1
  # munged checks that its key, socket and log folders are owned by munge and not writable by
  # others, and the munge user must be able to reach them.
  chmod 755 "$dir"
  runuser -u munge -- test -x "$dir" ||
    { echo "slurm_cluster: the munge user cannot reach $dir (a parent folder is closed to others)" >&2; return 1; }
  mkdir -p "$dir/munge" "$dir/munge-socket" "$dir/state" "$dir/spool" "$dir/log"
  chown munge:munge "$dir/munge" "$dir/munge-socket"
  chmod 700 "$dir/munge"
  chmod 755 "$dir/munge-socket"
  head -c 1024 /dev/urandom >"$dir/munge/munge.key"
  chown munge:munge "$dir/munge/munge.key"
  chmod 400 "$dir/munge/munge.key"
  runuser -u munge -- munged --socket="$dir/munge-socket/munge.socket" --key-file="$dir/munge/munge.key" \
    --pid-file="$dir/munge-socket/munged.pid" --log-file="$dir/munge/munged.log" \
    --seed-file="$dir/munge/munged.seed" || { echo "slurm_cluster: munged did not start" >&2; return 1; }

  local mem ctld_port slurmd_port
  mem=$(awk '/^MemTotal:/ { print int($2 / 1024) - 1024 }' /proc/meminfo)
  ctld_port=$(slurm_cluster_port) && slurmd_port=$(slurm_cluster_port) || return 1
  # The settings Slurm 22.05 needs on one node: DefMemPerCPU (else one job at a time) and
  # immediate scheduling (else seconds between jobs).
  cat >"$dir/slurm.conf" <<EOF
ClusterName=vprtest
SlurmctldHost=localhost
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$dir/munge-socket/munge.socket
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
DefMemPerCPU=512
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0,bf_interval=1
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
StateSaveLocation=$dir/state
SlurmdSpoolDir=$dir/spool
SlurmctldPidFile=$dir/slurmctld.pid
SlurmdPidFile=$dir/slurmd.pid
SlurmctldLogFile=$dir/log/slurmctld.log
SlurmdLogFile=$dir/log/slurmd.log
NodeName=localhost NodeAddr=127.0.0.1 CPUs=$(nproc) RealMemory=$mem State=UNKNOWN
PartitionName=test Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
  export SLURM_CONF="$dir/slurm.conf"
  slurmctld -f "$SLURM_CONF" || { echo "slurm_cluster: slurmctld did not start: $(tail -3 "$dir/log/slurmctld.log")" >&2; return 1; }
  # The node is named localhost; the machine's hostname is not.
  slurmd -f "$SLURM_CONF" -N localhost || { echo "slurm_cluster: slurmd did not start: $(tail -3 "$dir/log/slurmd.log")" >&2; return 1; }
  local i state
  for i in $(seq 100); do
    state=$(sinfo -h -n localhost -o %T 2>/dev/null)
    [ "$state" = idle ] && return 0
    sleep 0.2
  done
  echo "slurm_cluster: the node did not become idle (state '$state'); logs in $dir/log" >&2
  return 1
}

slurm_cluster_stop() {
  local dir=${1:?folder} f pid pids=()
  for f in "$dir/slurmd.pid" "$dir/slurmctld.pid" "$dir/munge-socket/munged.pid"; do
    [ -s "$f" ] || continue
    pid=$(cat "$f")
    kill "$pid" 2>/dev/null && pids+=("$pid")
  done
  local i
  for pid in "${pids[@]}"; do
    for i in $(seq 100); do
      kill -0 "$pid" 2>/dev/null || break
      sleep 0.1
    done
    kill -0 "$pid" 2>/dev/null && kill -9 "$pid" 2>/dev/null
  done
  return 0
}

if [ "${BASH_SOURCE[0]}" = "$0" ]; then
  case ${1:-} in
    start) slurm_cluster_start "${2:?usage: $0 start DIR}" && echo "export SLURM_CONF=$SLURM_CONF" ;;
    stop) slurm_cluster_stop "${2:?usage: $0 stop DIR}" ;;
    *) echo "usage: $0 start|stop DIR" >&2; exit 2 ;;
  esac
fi
