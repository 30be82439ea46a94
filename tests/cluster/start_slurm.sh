#!/usr/bin/env bash
# Start a private one-node SLURM cluster (munge + slurmctld + slurmd) for tests.
#
#   tests/cluster/start_slurm.sh [STATE_DIR]      (needs root)
#
# Installs Debian's slurmctld, slurmd, slurm-client and munge with apt-get when they
# are missing. Everything else lives under STATE_DIR (default: a new /tmp dir): its
# own munge key and socket, slurm.conf (no cgroups, no accounting database), spool,
# logs and PID files, and ports that are free on this host; the system's munge is not
# used. The one thing outside STATE_DIR is the symlink /etc/slurm/slurm.conf -> ours
# (see below), so one such cluster runs per host, and none where the host has a SLURM
# set-up of its own. On success it prints the state dir and writes STATE_DIR/env.sh
# (`export SLURM_CONF=...`); source that before sbatch/squeue/snakemake. Stop it with
# tests/cluster/stop_slurm.sh STATE_DIR.
#
# Exit status: 0 cluster idle and ready; 77 no cluster possible here (not root, no
# apt-get, packages cannot be installed, the host has its own /etc/slurm/slurm.conf):
# callers skip; 75 another test cluster is running (one per host: see the
# /etc/slurm/slurm.conf link below), try again later; anything else: a real failure.
set -euo pipefail

readonly SKIP=77 BUSY=75
log() { printf 'start_slurm: %s\n' "$*" >&2; }
skip() { log "cannot start a cluster here: $*"; exit "$SKIP"; }

[[ $(id -u) -eq 0 ]] || skip "needs root (running as uid $(id -u))"

have_all() {
  command -v slurmctld >/dev/null && command -v slurmd >/dev/null &&
    command -v sbatch >/dev/null && command -v munged >/dev/null
}
if ! have_all; then
  command -v apt-get >/dev/null || skip "slurm is not installed and there is no apt-get"
  pkgs=(slurmctld slurmd slurm-client munge)
  export DEBIAN_FRONTEND=noninteractive
  log "installing ${pkgs[*]} with apt-get"
  if ! apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >/tmp/start_slurm_apt.log 2>&1; then
    log "apt-get install failed; running apt-get update once and retrying"
    apt-get update -qq >>/tmp/start_slurm_apt.log 2>&1 || true
    apt-get install -y -qq --no-install-recommends "${pkgs[@]}" >>/tmp/start_slurm_apt.log 2>&1 ||
      skip "apt-get could not install ${pkgs[*]} (see /tmp/start_slurm_apt.log)"
  fi
  have_all || skip "packages installed but slurmctld/slurmd/sbatch/munged still missing"
fi
id munge >/dev/null 2>&1 || skip "the munge package did not create user 'munge'"

state=${1:-$(mktemp -d /tmp/jamming-slurm.XXXXXX)}
mkdir -p "$state"
state=$(cd "$state" && pwd)
# munged runs as user munge and must reach its directory.
chmod 755 "$state"
if [[ -e $state/run/slurmctld.pid ]] && kill -0 "$(cat "$state/run/slurmctld.pid")" 2>/dev/null; then
  log "a cluster is already running from $state; stop it first"; exit 1
fi
mkdir -p "$state"/{run,log,spool/ctld,spool/d}

# Snakemake's job step plugin drops SLURM_* variables (SLURM_CONF too) before its
# inner srun, which then only finds the default /etc/slurm/slurm.conf: point that at
# ours with a symlink, unless the host has a SLURM set-up of its own.
etc_conf=/etc/slurm/slurm.conf
mkdir -p /etc/slurm
if [[ -L $etc_conf ]]; then
  other=$(dirname "$(readlink "$etc_conf")")
  if [[ $other != "$state" && -f $other/run/slurmctld.pid ]] &&
    kill -0 "$(cat "$other/run/slurmctld.pid")" 2>/dev/null; then
    log "another test cluster is running from $other"; exit "$BUSY"
  fi
  rm -f "$etc_conf"  # left by a cluster that is gone
elif [[ -e $etc_conf ]]; then
  skip "$etc_conf exists: this host has its own SLURM set-up, which is left alone"
fi
ln -s "$state/slurm.conf" "$etc_conf" 2>/dev/null || { log "another test cluster took $etc_conf"; exit "$BUSY"; }
# From here on a failure stops whatever was started (by PID files) and drops the link.
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
trap 'rc=$?; ((rc == 0)) || "$here/stop_slurm.sh" "$state" >&2 || true' EXIT

# --- munge: private key, socket and PID file -----------------------------------
mdir=$state/munge
mkdir -p "$mdir"
if [[ ! -s $mdir/munge.key ]]; then
  dd if=/dev/urandom of="$mdir/munge.key" bs=1024 count=1 status=none
fi
chown -R munge:munge "$mdir"
# munged wants the socket's directory searchable by all, the key private.
chmod 755 "$mdir"
chmod 400 "$mdir/munge.key"
socket=$mdir/munge.socket
runuser -u munge -- /usr/sbin/munged --socket="$socket" --key-file="$mdir/munge.key" \
  --pid-file="$mdir/munged.pid" --log-file="$mdir/munged.log" --seed-file="$mdir/munged.seed" \
  --num-threads=2 || { log "munged did not start:"; tail -n 20 "$mdir/munged.log" >&2 || true; exit 1; }
for _ in $(seq 50); do [[ -S $socket ]] && break; sleep 0.1; done
munge -n -S "$socket" | unmunge -S "$socket" >/dev/null ||
  { log "munge round trip failed"; tail -n 20 "$mdir/munged.log" >&2; exit 1; }

# --- ports: the first free pair from 6817 up (or SLURMCTLD_PORT/SLURMD_PORT) -----
port_busy() { (exec 3<>"/dev/tcp/127.0.0.1/$1") 2>/dev/null; }
ctld_port=${SLURMCTLD_PORT:-}
slurmd_port=${SLURMD_PORT:-}
if [[ -z $ctld_port || -z $slurmd_port ]]; then
  for ((p = 6817; p < 6917; p += 2)); do
    if ! port_busy "$p" && ! port_busy $((p + 1)); then
      ctld_port=$p; slurmd_port=$((p + 1)); break
    fi
  done
  [[ -n $ctld_port ]] || { log "no free port pair in 6817-6917"; exit 1; }
fi

# --- slurm.conf ----------------------------------------------------------------
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(awk '/MemTotal/ {printf "%d", $2 / 1024 * 0.8}' /proc/meminfo)
conf=$state/slurm.conf
cat >"$conf" <<CONF
# Written by tests/cluster/start_slurm.sh: one node, no cgroups, no accounting.
ClusterName=jamming-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$socket
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc=$state/log/jobcomp.txt
# squeue is the status command: finished jobs must stay visible long enough.
MinJobAge=3600
KillWait=5
InactiveLimit=0
ReturnToService=2
MailProg=/bin/true
DefMemPerCPU=500
StateSaveLocation=$state/spool/ctld
SlurmdSpoolDir=$state/spool/d
SlurmctldPidFile=$state/run/slurmctld.pid
SlurmdPidFile=$state/run/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf
printf 'export SLURM_CONF=%q\n' "$conf" >"$state/env.sh"


wait_for() {  # wait_for SECONDS DESCRIPTION COMMAND...
  local limit=$1 what=$2; shift 2
  local t0=$SECONDS
  until "$@" >/dev/null 2>&1; do
    if ((SECONDS - t0 > limit)); then log "timed out after ${limit}s waiting for $what"; return 1; fi
    sleep 0.5
  done
}
ctld_up() { scontrol ping | grep -q 'is UP'; }
node_idle() { [[ $(sinfo -h -o %T | head -n 1) == idle ]]; }
fail() {
  log "$1"
  for f in "$state"/log/slurm*.log; do log "--- $f"; tail -n 20 "$f" >&2 || true; done
  exit 1
}

/usr/sbin/slurmctld -i -f "$conf" || fail "slurmctld did not start"
wait_for 60 "slurmctld to answer ping" ctld_up || fail "slurmctld is not up"
/usr/sbin/slurmd -f "$conf" || fail "slurmd did not start"
wait_for 60 "the node to be idle" node_idle || fail "node is not idle: $(sinfo -h -o '%T %E' 2>&1)"
log "cluster up: $host, $cpus CPUs, ${mem_mb} MB, ports $ctld_port/$slurmd_port, state $state"
echo "$state"
