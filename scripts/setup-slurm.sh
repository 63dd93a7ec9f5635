#!/usr/bin/env bash
# Brings up a real single-host Slurm (Debian's slurm-wlm 22.05 + munge) for the integration tests that
# submit jobs with sbatch: one node named after `hostname -s` at 127.0.0.1 with all of this host's CPUs,
# one default partition `debug`, no accounting, jobs run as the submitting user (root included).
# Idempotent: installs only when sbatch/slurmctld/slurmd/munged is missing, rewrites /etc/slurm/{slurm,cgroup}.conf only when
# they differ (restarting the daemons then), starts munged/slurmctld/slurmd only when not running, and
# waits (bounded) for the node to be idle. Prints one line: `slurm: node <name> <state> ...`.
# Job submit -> COMPLETED takes about 1 s (3 s with Slurm's default SchedulerParameters); finished jobs
# stay in `scontrol show job` for MinJobAge=300 s. Logs: /var/log/slurm/slurm{ctld,d}.log.
# Stop by hand: kill $(pgrep -x slurmd) $(pgrep -x slurmctld) $(pgrep -x munged).
set -euo pipefail

sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
t0=$(date +%s.%N)

# --- packages -------------------------------------------------------------------------------------
if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
  || ! command -v munged >/dev/null; then
  inst() { $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq slurm-wlm munge >/dev/null; }
  inst || { $sudo apt-get update -qq && inst; }
fi

# --- host name resolves (slurmd requires NodeName == hostname -s; all addresses are 127.0.0.1) ------
node="$(hostname -s)"
if ! getent hosts "$node" >/dev/null; then
  echo "127.0.0.1 $node" | $sudo tee -a /etc/hosts >/dev/null
fi

# --- configuration --------------------------------------------------------------------------------
cpus="$(nproc)"
mem_mb=$(( $(awk '/^MemTotal:/ {print $2}' /proc/meminfo) / 1024 ))
mem_mb=$(( mem_mb > 2048 ? mem_mb - 1024 : mem_mb * 9 / 10 ))

slurm_conf="$(cat <<EOF
# Written by scripts/setup-slurm.sh: one node on this host, tuned for fast turnaround of short jobs.
ClusterName=stride
SlurmctldHost=${node}(127.0.0.1)
SlurmUser=slurm
AuthType=auth/munge
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0,sched_min_interval=0,bf_interval=5
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
# Finished/cancelled jobs stay visible to \`scontrol show job\` for MinJobAge seconds (at least).
MinJobAge=300
KillWait=5
OverTimeLimit=0
InactiveLimit=0
MessageTimeout=10
SlurmdTimeout=60
SlurmctldTimeout=60
StateSaveLocation=/var/spool/slurmctld
SlurmdSpoolDir=/var/spool/slurmd
SlurmctldPidFile=/run/slurmctld.pid
SlurmdPidFile=/run/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
NodeName=${node} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${mem_mb} State=UNKNOWN
PartitionName=debug Nodes=${node} Default=YES MaxTime=INFINITE State=UP
EOF
)"
cgroup_conf="$(cat <<EOF
# Written by scripts/setup-slurm.sh. cgroup/v2 fails on this hybrid host ("Hybrid mode is not supported").
CgroupPlugin=cgroup/v1
CgroupAutomount=no
ConstrainCores=no
ConstrainRAMSpace=no
EOF
)"

changed=0
write_if_changed() { # path content
  if [ ! -f "$1" ] || [ "$(cat "$1")" != "$2" ]; then
    printf '%s\n' "$2" | $sudo tee "$1" >/dev/null
    changed=1
  fi
}
$sudo mkdir -p /etc/slurm
write_if_changed /etc/slurm/slurm.conf "$slurm_conf"
write_if_changed /etc/slurm/cgroup.conf "$cgroup_conf"

$sudo mkdir -p /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
$sudo chown slurm:slurm /var/spool/slurmctld /var/spool/slurmd /var/log/slurm
$sudo chmod 755 /var/spool/slurmctld /var/spool/slurmd /var/log/slurm

# --- daemons --------------------------------------------------------------------------------------
# Live processes only: PID 1 of this VM reaps orphans late, so a dead daemon can linger as a zombie.
running() { pgrep -x -r D,I,R,S "$1" >/dev/null; }
stop() { # process name
  local pids
  pids="$(pgrep -x -r D,I,R,S "$1" || true)"
  [ -n "$pids" ] || return 0
  # shellcheck disable=SC2086
  $sudo kill $pids
  for _ in $(seq 50); do running "$1" || return 0; sleep 0.2; done
  # shellcheck disable=SC2086
  $sudo kill -9 $pids 2>/dev/null || true
}
if [ "$changed" = 1 ]; then stop slurmd; stop slurmctld; fi

if ! running munged; then
  $sudo mkdir -p /etc/munge /run/munge /var/log/munge /var/lib/munge
  $sudo chown munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge
  $sudo chmod 700 /etc/munge /var/log/munge
  $sudo chmod 755 /run/munge
  [ -f /etc/munge/munge.key ] || $sudo runuser -u munge -- /usr/sbin/mungekey --create
  $sudo runuser -u munge -- /usr/sbin/munged
fi
for _ in $(seq 50); do munge -n </dev/null >/dev/null 2>&1 && break; sleep 0.1; done

running slurmctld || $sudo /usr/sbin/slurmctld
for _ in $(seq 100); do scontrol ping 2>/dev/null | grep -q UP && break; sleep 0.2; done
running slurmd || $sudo /usr/sbin/slurmd

# --- wait for the node ----------------------------------------------------------------------------
state=""
for i in $(seq 150); do # 30 s
  state="$(sinfo -h -n "$node" -o %T 2>/dev/null | head -1 || true)"
  case "$state" in
    idle|mixed|allocated|completing) break ;;
    down*|drain*|fail*) [ $((i % 10)) = 1 ] && $sudo scontrol update nodename="$node" state=resume 2>/dev/null || true ;;
  esac
  sleep 0.2
done
secs=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
case "$state" in
  idle|mixed|allocated|completing)
    echo "slurm: node $node $state (CPUs=$cpus RealMemory=$mem_mb, partition debug) in ${secs}s" ;;
  *)
    echo "slurm: node $node not ready (state '${state:-none}') after ${secs}s; see /var/log/slurm/" >&2
    exit 1 ;;
esac
