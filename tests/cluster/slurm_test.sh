#!/usr/bin/env bash
# The README's cluster recipes, run for real (issue #20).
#
#   bash tests/cluster/slurm_test.sh [path/to/throwsim]
#
# Builds a throwaway single-node Slurm cluster (Debian's slurmctld, slurmd, slurm-client and
# munge; every file of it under one temporary folder, its daemons on private ports of
# 127.0.0.1, no systemd) and checks, each against a single `throwsim batch` of the same
# experiment, byte for byte (the CSV and its .meta.json):
#
#   1. slurm:    README.md's job script (<!-- slurm-job -->) and its submission with the
#                merge as a dependent job (<!-- slurm-submit -->), sizes changed only;
#   2. parallel: README.md's GNU parallel commands (<!-- parallel-commands -->);
#   3. cancel:   one task of the array cancelled mid-run, the merge that then never starts
#                cancelled, and the same submission again: the cut shard goes on from its
#                rows, the finished ones end at once, and the merge is the single run.
#   4. other CPU: the job script again, its tasks on a node whose CPU is older than the one
#                that built the binary (qemu-x86_64 -cpu Nehalem: SSE4.2, no AVX), which
#                must run it, at the baseline level, to the single run's bytes.
#
# Needs root (it starts the daemons) and the packages above plus `parallel` and
# `qemu-user`; .ci/run
# installs them where missing. Without them it prints SKIPPED and exits 0, except under CI
# (CI set), where it fails. Every daemon it starts is stopped by its PID when it ends,
# however it ends (short of SIGKILL). KEEP_CLUSTER_TMP=1 keeps the temporary folder.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
root=$(cd "$here/../.." && pwd)
readme=$root/README.md
started=$SECONDS

say() { echo "cluster: $*"; }
fail() {
  echo "cluster: FAILED: $*" >&2
  exit 1
}
skip() {
  say "SKIPPED: $*"
  if [ -n "${CI:-}" ]; then
    fail "under CI (CI set) this test must run"
  fi
  echo "cluster: 0 passed, 0 failed, 4 skipped"
  exit 0
}

# The jobs of this cluster (all ours) that have not ended, or only those of job $1.
active() {
  squeue -h -t PENDING,CONFIGURING,RUNNING,SUSPENDED,COMPLETING -o %i ${1:+-j "$1"}
}

[ "$(id -u)" = 0 ] || skip "needs root (it starts munged, slurmctld and slurmd)"
missing=()
for c in munged mungekey slurmctld slurmd sbatch squeue sinfo scontrol scancel parallel qemu-x86_64; do
  command -v "$c" >/dev/null 2>&1 || missing+=("$c")
done
if [ ${#missing[@]} -gt 0 ]; then
  skip "missing ${missing[*]}: apt-get install slurmctld slurmd slurm-client munge parallel qemu-user"
fi

# The binary under test: the argument, else the workspace's release build.
if [ $# -ge 1 ]; then
  bin=$(realpath "$1")
else
  (cd "$root" && cargo build --release --locked --quiet --bin throwsim)
  bin=${CARGO_TARGET_DIR:-$root/target}/release/throwsim
fi
[ -x "$bin" ] || fail "$bin: no such executable"

# --- the README's blocks ---------------------------------------------------------------

# The lines of README.md between <!-- NAME --> and <!-- /NAME -->, without the fences.
block() {
  local text
  text=$(sed -n "/^<!-- $1 -->\$/,/^<!-- \/$1 -->\$/p" "$readme" | sed '1d;$d' | sed '/^```/d')
  [ -n "$text" ] || fail "README.md has no <!-- $1 --> ... <!-- /$1 --> block"
  printf '%s\n' "$text"
}
# $1 with $2 replaced by $3 (plain strings), failing if $2 is not in it.
replaced() {
  case "$1" in
  *"$2"*) printf '%s\n' "${1//"$2"/"$3"}" ;;
  *) fail "README.md's block no longer has '$2' (the test changes it): update the test" ;;
  esac
}
job=$(block slurm-job)
submit=$(block slurm-submit)
par=$(block parallel-commands)

# --- the cluster -----------------------------------------------------------------------

tmp=$(mktemp -d "${TMPDIR:-/tmp}/throwsim-slurm.XXXXXX")
chmod 700 "$tmp"
pids=() names=() # the daemons started, in order
cleanup() {
  local rc=$? p
  trap - EXIT INT TERM
  if [ ${#pids[@]} -gt 0 ]; then
    # Jobs first, so that no slurmstepd outlives slurmd; then the daemons, by PID.
    if kill -0 "${pids[1]:-0}" 2>/dev/null; then
      scancel --quiet --user=root 2>/dev/null || true
      for _ in $(seq 50); do
        [ -z "$(active 2>/dev/null)" ] && break
        sleep 0.2
      done
    fi
    for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
      p=${pids[i]}
      kill "$p" 2>/dev/null || continue
      for _ in $(seq 50); do
        kill -0 "$p" 2>/dev/null || break
        sleep 0.1
      done
      kill -9 "$p" 2>/dev/null || true
      wait "$p" 2>/dev/null || true
    done
  fi
  if [ "$rc" != 0 ]; then
    for n in "${names[@]}"; do
      f=$tmp/log/$n.log
      [ -s "$f" ] || f=$tmp/log/$n.stdout
      [ -s "$f" ] || continue
      echo "--- the last lines of $n's log" >&2
      tail -n 10 "$f" >&2
    done
  fi
  if [ -n "${KEEP_CLUSTER_TMP:-}" ]; then
    say "kept $tmp"
  else
    rm -rf "$tmp"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'echo "cluster: interrupted" >&2; exit 130' INT
trap 'echo "cluster: terminated" >&2; exit 143' TERM

mkdir -p "$tmp"/{munge,state,spool,run,log}
chmod 700 "$tmp/munge"

# A port of 127.0.0.1 that nothing listens on.
free_port() {
  local p
  for _ in $(seq 100); do
    p=$((20000 + RANDOM % 30000))
    if ! (exec 3<>"/dev/tcp/127.0.0.1/$p") 2>/dev/null; then
      echo "$p"
      return
    fi
  done
  fail "no free port on 127.0.0.1"
}
cport=$(free_port)
dport=$(free_port)
while [ "$dport" = "$cport" ]; do dport=$(free_port); done
node=$(hostname -s)
cpus=$(nproc)
mem=$(free -m | awk '/^Mem:/ { print int($2 * 0.9) }')

sock=$tmp/munge/munge.socket
mungekey --create --keyfile="$tmp/munge/munge.key" --force
chmod 600 "$tmp/munge/munge.key"
munged --foreground --force --socket="$sock" --key-file="$tmp/munge/munge.key" \
  --pid-file="$tmp/run/munged.pid" --log-file="$tmp/log/munged.log" \
  --seed-file="$tmp/munge/munged.seed" >"$tmp/log/munged.stdout" 2>&1 &
pids+=($!) names+=(munged)

export SLURM_CONF=$tmp/slurm.conf
: >"$tmp/plugstack.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=throwsimtest
SlurmctldHost=$node(127.0.0.1)
SlurmctldPort=$cport
SlurmdPort=$dport
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket=$sock
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/run/slurmctld.pid
SlurmdPidFile=$tmp/run/slurmd.pid
SlurmctldLogFile=$tmp/log/slurmctld.log
SlurmdLogFile=$tmp/log/slurmd.log
PlugStackConfig=$tmp/plugstack.conf
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
SlurmdParameters=config_overrides
ReturnToService=2
MpiDefault=none
JobCompType=jobcomp/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MailProg=/bin/true
KillWait=2
SchedulerParameters=batch_sched_delay=0
NodeName=$node NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF

for _ in $(seq 50); do
  [ -S "$sock" ] && break
  kill -0 "${pids[0]}" 2>/dev/null || fail "munged stopped while starting"
  sleep 0.1
done
munge -n -S "$sock" | unmunge -S "$sock" >/dev/null || fail "munge does not answer on $sock"

slurmctld -D -f "$SLURM_CONF" >"$tmp/log/slurmctld.stdout" 2>&1 &
pids+=($!) names+=(slurmctld)
slurmd -D -N "$node" -f "$SLURM_CONF" >"$tmp/log/slurmd.stdout" 2>&1 &
pids+=($!) names+=(slurmd)

# Wait for the node to be idle.
state=
for _ in $(seq 300); do
  for i in 1 2; do
    kill -0 "${pids[i]}" 2>/dev/null || fail "${names[i]} stopped while starting"
  done
  state=$(sinfo -h -n "$node" -o %T 2>/dev/null || true)
  [ "$state" = idle ] && break
  sleep 0.2
done
[ "$state" = idle ] || fail "node $node is '$state', not idle, after 60 s"
say "single-node cluster up in $((SECONDS - started)) s (slurmctld :$cport, slurmd :$dport, $cpus CPUs)"

# --- helpers ---------------------------------------------------------------------------

# The logs of the tasks of job $1 that did not complete, on stderr.
failed_logs() {
  local line log
  scontrol -o show job "$1" | grep -v 'JobState=COMPLETED' | while read -r line; do
    log=$(printf '%s\n' "$line" | grep -o 'StdOut=[^ ]*' | cut -d= -f2)
    echo "--- $(printf '%s\n' "$line" | grep -o 'JobId=[0-9]* \(ArrayJobId=[0-9]* ArrayTaskId=[0-9]*\)\?\|JobState=[A-Z_]*\|ExitCode=[0-9:]*' | tr '\n' ' ')" >&2
    if [ -f "$log" ]; then tail -n 5 "$log" >&2; fi
  done
}
# Wait until no job is left; fail at once if one waits on a dependency that can no
# longer be met (a task before it failed).
wait_queue() {
  local never
  for _ in $(seq 900); do
    [ -z "$(active)" ] && return
    never=$(squeue -h -t PENDING -o '%i %r' | awk '$2 == "DependencyNeverSatisfied" { print $1 }')
    if [ -n "$never" ]; then
      failed_logs "$ARRAY"
      fail "job $never will never start: a job it depends on failed (above)"
    fi
    sleep 0.2
  done
  squeue >&2
  fail "jobs still queued after 180 s"
}
# Fail unless every task of job $1 COMPLETED.
completed() {
  if scontrol -o show job "$1" | grep -vq 'JobState=COMPLETED'; then
    failed_logs "$1"
    fail "job $1 did not complete (above)"
  fi
}
# A project folder as a user has it: the spec and experiments/chapter3/SHORT1.ron, the
# latter with its grid axes from $2 to $3 (the whole grid for 0.020 0.340).
project() {
  mkdir -p "$1/model-spec" "$1/experiments/chapter3"
  cp "$root/model-spec/arm.ron" "$1/model-spec/arm.ron"
  local short1=$root/experiments/chapter3/SHORT1.ron
  [ "$(grep -c 'from: 0.020, to: 0.340' "$short1")" = 3 ] ||
    fail "$short1 no longer has three axes 'from: 0.020, to: 0.340': update the test"
  sed "s/from: 0.020, to: 0.340/from: $2, to: $3/" "$short1" >"$1/experiments/chapter3/SHORT1.ron"
}
# The single run of the project folder $1's SHORT1, into $1/out/SHORT1.csv.
single_run() {
  (cd "$1" && "$bin" batch experiments/chapter3/SHORT1.ron --quiet --out out/SHORT1.csv) >/dev/null
}
# Fail unless $1/out/SHORT1.csv and its record are byte for byte those of $2.
same_as_single() {
  local f
  for f in SHORT1.csv SHORT1.csv.meta.json; do
    [ -f "$1/out/$f" ] || fail "$3: $1/out/$f was not written"
    cmp "$2/out/$f" "$1/out/$f" || fail "$3: $1/out/$f differs from the single run's"
  done
}
# Submit README.md's submission block (the job script edited by $2) in folder $1; sets
# ARRAY and MERGE to the two job ids.
submit() {
  printf '%s\n' "$2" >"$1/shards.sh"
  local out
  out=$(cd "$1" && eval "$submit"$'\n'"echo \"array=\$JID\"" 2>&1) ||
    fail "README.md's submission failed in $1: $out"
  ARRAY=$(printf '%s\n' "$out" | sed -n 's/^array=\([0-9]*\).*/\1/p')
  MERGE=$(printf '%s\n' "$out" | sed -n 's/^Submitted batch job \([0-9]*\).*/\1/p')
  if [ -z "$ARRAY" ] || [ -z "$MERGE" ]; then fail "the submission printed no job ids: $out"; fi
}
passed=0

# --- 1. the job array and the dependent merge --------------------------------------------

t=$SECONDS
small=$tmp/small-single
project "$small" 0.200 0.260 # 4^3 = 64 throws
single_run "$small"
dir=$tmp/slurm
project "$dir" 0.200 0.260
script=$(replaced "$job" "--array=1-16" "--array=1-3")
script=$(replaced "$script" "--cpus-per-task=4" "--cpus-per-task=1")
# The binary where the README installs it, $HOME/bin/throwsim, and no THROWSIM set.
mkdir -p "$tmp/home/bin"
cp "$bin" "$tmp/home/bin/throwsim"
(
  export HOME=$tmp/home
  unset THROWSIM
  submit "$dir" "$script"
  echo "$ARRAY $MERGE" >"$dir/ids"
)
read -r ARRAY MERGE <"$dir/ids"
wait_queue
completed "$ARRAY"
completed "$MERGE"
ls "$dir"/out/SHORT1.shard{1of3,2of3,3of3}.csv >/dev/null
same_as_single "$dir" "$small" "slurm"
passed=$((passed + 1))
say "ok: slurm: 3 array tasks and the dependent merge equal the single run ($((SECONDS - t)) s)"

# --- 2. GNU parallel ---------------------------------------------------------------------

t=$SECONDS
dir=$tmp/parallel
project "$dir" 0.200 0.260
cmds=$(replaced "$par" "N=8" "N=3")
# Twice, as after an interruption: the second time the shards are done and out/ holds
# the merged file too, which the merge's glob must not take for a shard.
for run in first second; do
  (
    cd "$dir"
    THROWSIM=$bin eval "$cmds"
  ) >"$tmp/log/parallel.out" 2>&1 || {
    cat "$tmp/log/parallel.out" >&2
    fail "parallel: the README's commands failed, run a $run time"
  }
  ls "$dir"/out/SHORT1.shard{1of3,2of3,3of3}.csv >/dev/null
  same_as_single "$dir" "$small" "parallel ($run run)"
done
passed=$((passed + 1))
say "ok: parallel: 3 shards and the merge equal the single run, run twice ($((SECONDS - t)) s)"

# --- 3. a task cancelled mid-run, submitted again ----------------------------------------

t=$SECONDS
full=$tmp/full-single
project "$full" 0.100 0.340 # 13^3 = 2,197 throws
single_run "$full"
dir=$tmp/cancel
project "$dir" 0.100 0.340
script=$(replaced "$job" "--array=1-16" "--array=1-4")
script=$(replaced "$script" "--cpus-per-task=4" "--cpus-per-task=1")
export THROWSIM=$bin
# Rows written 8 at a time (a test-only knob; the rows do not depend on it), so that a
# cancel leaves a shard with some of its rows.
export THROWSIM_BATCH_CHUNK=8
len=2197
size() { echo $(($1 * len / 4 - ($1 - 1) * len / 4)); }
shard() { echo "$dir/out/SHORT1.shard${1}of4.csv"; }
# The complete rows of shard $1 (0 if it has no file yet).
rows() {
  local f
  f=$(shard "$1")
  if [ -f "$f" ]; then echo $(($(wc -l <"$f") - 1)); else echo 0; fi
}
# Wait until shard $1 has more than $2 rows; fail if it ends before a cancel can cut it.
wait_rows() {
  for _ in $(seq 1200); do
    [ "$(rows "$1")" -gt "$2" ] && break
    sleep 0.05
  done
  [ "$(rows "$1")" -gt "$2" ] || fail "cancel: shard $1/4 has no more than $2 rows 60 s on"
}
# Wait until array job $ARRAY has ended; then its merge must be left waiting for ever:
# cancel it.
merge_never_starts() {
  for _ in $(seq 600); do
    [ -z "$(active "$ARRAY")" ] && break
    sleep 0.2
  done
  [ -z "$(active "$ARRAY")" ] || fail "cancel: the array has not ended 120 s on"
  local reason
  for _ in $(seq 150); do # the reason is updated by the scheduler's next pass
    reason=$(squeue -h -j "$MERGE" -o '%T %r')
    [ "$reason" = "PENDING DependencyNeverSatisfied" ] && break
    sleep 0.2
  done
  [ "$reason" = "PENDING DependencyNeverSatisfied" ] ||
    fail "cancel: the merge is '$reason', not 'PENDING DependencyNeverSatisfied', 30 s on"
  scancel "$MERGE"
  wait_queue
  [ ! -e "$dir/out/SHORT1.csv" ] || fail "cancel: a merge was written from an unfinished array"
}
# Fail unless shard $1's log of job $ARRAY says it went on from $2 rows.
resumed_from() {
  local log=$dir/out/slurm-${ARRAY}_$1.log
  grep -q "; $2 were already done\$" "$log" ||
    fail "cancel: shard $1/4 did not go on from its $2 rows: $(cat "$log")"
}

# A task cancelled mid-run (as a node failure or a time limit would end it): the others
# finish, and the merge never starts.
submit "$dir" "$script"
wait_rows 1 0
scancel "${ARRAY}_1"
merge_never_starts
cut=$(rows 1)
[ "$cut" -lt "$(size 1)" ] || fail "cancel: shard 1/4 ended before its task was cancelled"
for k in 2 3 4; do
  [ "$(rows "$k")" = "$(size "$k")" ] || fail "cancel: shard $k/4 is not complete"
done
# The same submission again: shard 1 goes on from its rows, the others end at once, and
# the merge is the single run.
submit "$dir" "$script"
wait_queue
completed "$ARRAY"
completed "$MERGE"
unset THROWSIM_BATCH_CHUNK
resumed_from 1 "$cut"
for k in 2 3 4; do resumed_from "$k" "$(size "$k")"; done
same_as_single "$dir" "$full" "cancel"
passed=$((passed + 1))
say "ok: cancel: shard 1/4's task cancelled at $cut of its $(size 1) rows, submitted again, merged equal to the single run ($((SECONDS - t)) s)"

# --- 4. compute nodes with an older CPU than the build machine's -------------------------

t=$SECONDS
# The node's CPU: Nehalem (x86-64-v2, no AVX), emulated. The binary was built on this
# machine (AVX2 or AVX-512); a `-C target-cpu=native` build dies here with SIGILL.
node_cpu=Nehalem
older=$tmp/home/older-node-throwsim
cat >"$older" <<WRAP
#!/bin/sh
exec qemu-x86_64 -cpu $node_cpu "$bin" "\$@"
WRAP
chmod +x "$older"
level=$("$older" check 2>/dev/null | sed -n 's/^  lane kernels: compiled for \([a-z0-9]*\) .*/\1/p')
[ "$level" = baseline ] ||
  fail "other CPU: under qemu -cpu $node_cpu the binary runs at '$level', not the baseline"
dir=$tmp/other-cpu
project "$dir" 0.200 0.260
script=$(replaced "$job" "--array=1-16" "--array=1-3")
script=$(replaced "$script" "--cpus-per-task=4" "--cpus-per-task=1")
export THROWSIM=$older
submit "$dir" "$script"
wait_queue
completed "$ARRAY"
completed "$MERGE"
ls "$dir"/out/SHORT1.shard{1of3,2of3,3of3}.csv >/dev/null
same_as_single "$dir" "$small" "other CPU"
passed=$((passed + 1))
say "ok: other CPU: 3 array tasks on an emulated $node_cpu (baseline level) and the merge equal this machine's single run ($((SECONDS - t)) s)"

say "all in $((SECONDS - started)) s"
echo "cluster: $passed passed, 0 failed"
