#!/usr/bin/env bash
# Stop a cluster started by tests/cluster/start_slurm.sh STATE_DIR.
#
#   tests/cluster/stop_slurm.sh STATE_DIR [--remove]
#
# Cancels the cluster's jobs, then stops slurmd, slurmctld and munged by the PIDs in
# their PID files under STATE_DIR (never by process name, so nothing else on the host
# is touched), TERM first and KILL after 10 s, and removes the /etc/slurm/slurm.conf
# link that start_slurm.sh made. --remove deletes STATE_DIR afterwards.
set -uo pipefail

log() { printf 'stop_slurm: %s\n' "$*" >&2; }
state=${1:?usage: stop_slurm.sh STATE_DIR [--remove]}
[[ -d $state ]] || { log "no such state dir: $state"; exit 1; }

if [[ -f $state/slurm.conf ]]; then
  export SLURM_CONF=$state/slurm.conf
  if [[ -f $state/run/slurmctld.pid ]] && kill -0 "$(cat "$state/run/slurmctld.pid")" 2>/dev/null; then
    # Jobs' processes belong to slurmstepd, which outlives slurmd: end them first.
    scancel --full --quiet --user "$(id -un)" 2>/dev/null || true
    for _ in $(seq 20); do
      [[ -z $(squeue -h -t RUNNING,COMPLETING,PENDING -o %i 2>/dev/null) ]] && break
      sleep 0.5
    done
  fi
fi

stop_pid_file() {  # stop_pid_file PIDFILE EXPECTED_COMM
  local file=$1 comm=$2 pid
  [[ -f $file ]] || return 0
  pid=$(tr -dc 0-9 <"$file")
  [[ -n $pid ]] || return 0
  if ! kill -0 "$pid" 2>/dev/null; then rm -f "$file"; return 0; fi
  # Guard against a recycled PID: only signal the daemon the file names.
  if [[ $(cat "/proc/$pid/comm" 2>/dev/null) != "$comm" ]]; then
    log "PID $pid in $file is not $comm; leaving it alone"; return 0
  fi
  kill -TERM "$pid"
  for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
  if kill -0 "$pid" 2>/dev/null; then log "$comm ($pid) ignored TERM; sending KILL"; kill -KILL "$pid"; fi
  rm -f "$file"
  log "stopped $comm ($pid)"
}

stop_pid_file "$state/run/slurmd.pid" slurmd
stop_pid_file "$state/run/slurmctld.pid" slurmctld
stop_pid_file "$state/munge/munged.pid" munged

# start_slurm.sh linked /etc/slurm/slurm.conf to this cluster's config.
etc_conf=/etc/slurm/slurm.conf
if [[ -L $etc_conf && $(readlink "$etc_conf") == "$state/slurm.conf" ]]; then
  rm -f "$etc_conf"
fi

if [[ ${2:-} == --remove ]]; then
  rm -rf -- "$state"
fi
exit 0
