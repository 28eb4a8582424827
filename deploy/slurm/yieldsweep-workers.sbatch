#!/bin/bash
# yieldsweep workers as a Slurm job array: each array task is one worker on one CPU, leasing
# points from the server at $YIELDSWEEP_SERVER until the queue has been empty for
# $YIELDSWEEP_IDLE_EXIT seconds (then it exits 0 and frees its CPU), or until Slurm stops it.
#
#   export YIELDSWEEP_SERVER=http://head.example.org:8080
#   export YIELDSWEEP_WORKER_TOKEN_FILE=$HOME/.config/yieldsweep/worker.token   # chmod 600
#   sbatch --array=1-64%16 --time=04:00:00 deploy/slurm/yieldsweep-workers.sbatch
#
# --array=1-N%K starts N workers, at most K at once. The worker is exec'd, so it is the job's
# batch process and receives Slurm's signals itself: on SIGTERM (scancel, or the --signal below
# before the time limit) it sends the server a snapshot of its point, hands the point back to the
# queue and exits 0; the next worker to lease it resumes from the snapshot, so a point longer
# than the time limit completes across tasks. A worker killed outright loses at most
# $YIELDSWEEP_CHECKPOINT_MINUTES of work: its lease expires on the server and the point resumes
# from its last snapshot.
#
# The token is read from a file only you can read, never from the command line or the job's
# environment (sbatch stores a job's environment in the controller's state).
#
# Variables (all passed through sbatch's default --export=ALL):
#   YIELDSWEEP_SERVER             the server's URL (required)
#   YIELDSWEEP_WORKER_TOKEN_FILE  file holding the worker token, mode 0600 or 0400 (required)
#   YIELDSWEEP_WORKER_BIN         the worker executable (default: yieldsweep-worker on PATH)
#   YIELDSWEEP_IDLE_EXIT          seconds without a point before exiting (default 120)
#   YIELDSWEEP_POLL_MS            milliseconds between lease requests while idle (default 1000)
#   YIELDSWEEP_WORKER_NAME        name shown by the server (default HOST:slurm-JOBID_TASKID)
#   YIELDSWEEP_WORKER_BATCH       one-site points the worker runs at once as one batch (its default 16)
#   YIELDSWEEP_CHECKPOINT_MINUTES minutes between the snapshots of a running point (default 5)
#   YIELDSWEEP_WORKER_THREADS     threads within each step of a lattice point (default: the task's
#                                 --cpus-per-task, else 1); the results do not depend on it
#
#SBATCH --job-name=yieldsweep-worker
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --signal=B:TERM@60
#SBATCH --output=yieldsweep-worker-%A_%a.log
set -euo pipefail

fail() {
  echo "yieldsweep-workers.sbatch: $*" >&2
  exit 2
}

[ -n "${YIELDSWEEP_SERVER:-}" ] || fail "set YIELDSWEEP_SERVER to the server's URL, e.g. http://head:8080"
[ -z "${YIELDSWEEP_WORKER_TOKEN:-}" ] ||
  fail "YIELDSWEEP_WORKER_TOKEN is set: put the token in a file and pass YIELDSWEEP_WORKER_TOKEN_FILE instead"
token_file=${YIELDSWEEP_WORKER_TOKEN_FILE:-}
[ -n "$token_file" ] || fail "set YIELDSWEEP_WORKER_TOKEN_FILE to a file holding the worker token"
[ -f "$token_file" ] && [ -r "$token_file" ] || fail "cannot read the token file $token_file"
mode=$(stat -L -c %a "$token_file")
case $mode in
  [0-7]00) ;;
  *) fail "the token file $token_file is readable by others (mode $mode): chmod 600 it" ;;
esac

worker=${YIELDSWEEP_WORKER_BIN:-yieldsweep-worker}
command -v "$worker" >/dev/null || fail "no worker executable $worker (set YIELDSWEEP_WORKER_BIN)"

export YIELDSWEEP_SERVER YIELDSWEEP_WORKER_TOKEN_FILE
export YIELDSWEEP_IDLE_EXIT=${YIELDSWEEP_IDLE_EXIT:-120}
export YIELDSWEEP_WORKER_THREADS=${YIELDSWEEP_WORKER_THREADS:-${SLURM_CPUS_PER_TASK:-1}}
task="${SLURM_ARRAY_JOB_ID:-${SLURM_JOB_ID:-0}}_${SLURM_ARRAY_TASK_ID:-0}"
export YIELDSWEEP_WORKER_NAME=${YIELDSWEEP_WORKER_NAME:-"$(hostname -s):slurm-$task"}

echo "yieldsweep worker $YIELDSWEEP_WORKER_NAME: serving $YIELDSWEEP_SERVER, idle exit ${YIELDSWEEP_IDLE_EXIT} s"
exec "$worker" work
