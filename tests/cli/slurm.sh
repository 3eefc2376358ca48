#!/usr/bin/env bash
# The paper's rules on Slurm (docs/experiments.md, docs/vpr-slurm-sweep.md): vpr-slurm-sweep's
# interface, and on a one-node cluster started here (tests/cli/slurm_cluster.sh) a small sweep run
# with LAUNCH=srun and as job arrays, each giving what a local run gives.
. "$(dirname "$0")/lib.sh"
. "$(dirname "$0")/slurm_cluster.sh"

SWEEP="$VPR_BIN/vpr-slurm-sweep"
# The sweep of every run here: both cues (sl makes label maps with vpr-segment), two lambdas, two methods.
paper() {
  make -s -C "$VPR_SRC" -f Makefile.examples BUILD_DIR="$(dirname "$VPR_BIN")" DATASET=corridor \
    CUES="kc sl" LAMBDAS="0 16" METHODS="bf hbst" SLURM_MEM=1G "$@"
}

# Starts the cluster (skips the case, exit 77, where it cannot run) and stops it when the case ends.
cluster_up() {
  local why
  why=$(slurm_cluster_missing)
  if [ -n "$why" ]; then
    echo "SKIP: no one-node Slurm cluster here: $why" >&2
    exit 77
  fi
  CLUSTER="$WORK/cluster"
  chmod 755 "$WORK"  # the munge user must reach the cluster's folder
  trap 'slurm_cluster_stop "$CLUSTER"; rm -rf "$WORK"' EXIT
  slurm_cluster_start "$CLUSTER" || fail "the one-node cluster did not start"
}

# Rankings (without the seconds column and the preamble) and the table (without seconds per image)
# of two runs are equal.
same_results() {
  local a=$1 b=$2 f n=0
  for f in "$a"/rank.*.tsv; do
    [ -f "$b/${f##*/}" ] || fail "$b has no ${f##*/}"
    cmp -s <(grep -v '^#' "$f" | cut -f1-5) <(grep -v '^#' "$b/${f##*/}" | cut -f1-5) ||
      fail "${f##*/} differs between $a and $b"
    n=$((n + 1))
  done
  [ "$n" -eq 8 ] || fail "expected 8 rankings in $a, found $n"
  cmp -s <(cut -f1-7 "$a/table.tsv") <(cut -f1-7 "$b/table.tsv") || fail "table.tsv differs between $a and $b"
}

case_sweep_usage() {
  run "$SWEEP" --help
  expect_status 0
  expect_out_contains "Usage: vpr-slurm-sweep"
  run "$SWEEP" --version
  expect_status 0
  expect_out_contains "vpr-slurm-sweep (vpr-cues)"
  run "$SWEEP"
  expect_status 2
  expect_err_contains "no STAGES file"
  run "$SWEEP" --bogus x
  expect_status 2
  expect_err_contains "unknown option --bogus"
  run "$SWEEP" --cpus 0 x
  expect_status 2
  run "$SWEEP" "$WORK/none.txt"
  expect_status 1
  expect_err_contains "cannot read the stages file"
  printf 'a t1\nb\n' >"$WORK/bad.txt"
  run "$SWEEP" "$WORK/bad.txt"
  expect_status 1
  expect_err_contains "bad.txt:2: expected 'STAGE TARGET'"
  # Stages in order of first appearance, each an array depending on the one before; with at most
  # two tasks per array the three targets of stage b go two to a task.
  printf '# comment\na t1\nb t2\nb t3\n\nb t4\nc t5\n' >"$WORK/stages.txt"
  run "$SWEEP" --dry-run --max-array 2 --mem 2G --time 10 --sbatch-option=--qos=x -d "$WORK/state" "$WORK/stages.txt" -- -f M
  expect_status 0
  [ "$(grep -c '^sbatch ' "$WORK/stderr")" -eq 3 ] || fail "expected 3 sbatch commands: $err"
  grep '^sbatch ' "$WORK/stderr" | sed -n 2p | grep -q -- '--array=0-1 .*--mem=2G --time=10 --qos=x --dependency=afterok:DRYRUN' ||
    fail "stage b is not an array of 2 tasks after stage a: $err"
  grep '^sbatch ' "$WORK/stderr" | sed -n 1p | grep -q -- '--dependency' && fail "the first stage has a dependency: $err"
  [ "$(cat "$WORK/state/b.targets")" = "$(printf 't2\nt3\nt4')" ] || fail "stage b's targets: $(cat "$WORK/state/b.targets")"
  grep -q "make_cmd=(make -f M)" "$WORK/state/task.sh" || fail "task script lacks the make command: $(cat "$WORK/state/task.sh")"
}

# Local, LAUNCH=srun and job arrays give the same rankings; a second job-array run rewrites nothing.
case_cluster_sweeps_equal_local() {
  paper -j2 paper OUT="$WORK/local" >"$WORK/log" 2>&1 || fail "local make paper failed: $(tail -20 "$WORK/log")"
  cluster_up
  paper -j4 paper OUT="$WORK/srun" LAUNCH=srun >"$WORK/log" 2>&1 ||
    fail "make paper LAUNCH=srun failed: $(tail -20 "$WORK/log")"
  local steps
  steps=$(grep -c '_slurm_rpc_allocate_resources JobId=' "$CLUSTER/log/slurmctld.log")
  [ "$steps" -ge 30 ] || fail "LAUNCH=srun ran only $steps jobs through Slurm"
  same_results "$WORK/local" "$WORK/srun"

  paper paper-sbatch OUT="$WORK/sbatch" >"$WORK/log" 2>&1 ||
    fail "make paper-sbatch failed: $(tail -20 "$WORK/log")"
  grep -q "all 37 tasks of 7 stages succeeded" "$WORK/log" || fail "no success summary: $(cat "$WORK/log")"
  same_results "$WORK/local" "$WORK/sbatch"
  [ -s "$WORK/sbatch/fig-pr.sl.bf.svg" ] || fail "the report stage made no figures"

  # Sharded (SHARDS=4) as job arrays: stage shard is one array of 4 tasks (a shard's index and
  # ranking each), the merge a dependent job; the merged ranking is the local unsharded one. The
  # descriptors are the local run's (copied with their times, so that make does not remake them).
  mkdir -p "$WORK/sharded" && cp -p "$WORK/local"/{ref,query}.orb.h5 "$WORK/local"/{ref,query}.orb.kc0.h5 "$WORK/sharded/" ||
    fail "copying the descriptors"
  paper paper-sbatch SHARDS=4 CUES=kc LAMBDAS=0 METHODS=bf PAPER_STAGES="shard rank" OUT="$WORK/sharded" >"$WORK/log" 2>&1 ||
    fail "make paper-sbatch SHARDS=4 failed: $(tail -20 "$WORK/log")"
  grep -q "all 5 tasks of 2 stages succeeded" "$WORK/log" || fail "no sharded success summary: $(cat "$WORK/log")"
  cmp -s <(grep -v '^#' "$WORK/local/rank.orb.kc0.bf.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/sharded/rank.orb.kc0.bf.tsv" | cut -f1-5) ||
    fail "the merged ranking of 4 shards differs from the unsharded one"

  touch "$WORK/marker"
  sleep 1.1
  paper paper-sbatch OUT="$WORK/sbatch" >"$WORK/log2" 2>&1 || fail "second paper-sbatch failed: $(tail -20 "$WORK/log2")"
  local rewritten
  rewritten=$(find "$WORK/sbatch" -path "$WORK/sbatch/slurm" -prune -o -newer "$WORK/marker" -type f -print)
  [ -z "$rewritten" ] || fail "a second job-array run rewrote: $rewritten"
}

# A failing task fails the sweep, names its target and log; the later stages do not run.
case_cluster_sweep_fails() {
  cluster_up
  run paper paper-sbatch OUT="$WORK/out" LAMBDAS=0 CUES=kc METHOD_hbst=hbst:leaf=nonsense
  [ "$status" -ne 0 ] || fail "a sweep with a failing task succeeded: $err"
  expect_err_contains "stage index task 1 failed: $WORK/out/ref.orb.kc0.hbst.vpri; log: $WORK/out/slurm/logs/index-1.log"
  expect_err_contains "stage rank: 2 of 2 tasks did not run"
  expect_err_contains "the sweep failed"
  grep -q "leaf=nonsense: is not a number" "$WORK/out/slurm/logs/index-1.log" || fail "the task's log lacks vpr-index's error"
  [ -s "$WORK/out/ref.orb.kc0.bf.vpri" ] || fail "the task that could run did not"
  [ ! -e "$WORK/out/ref.orb.kc0.hbst.vpri" ] || fail "the failed task left its target"
  [ ! -e "$WORK/out/table.tsv" ] || fail "the report ran after a failure"
  # A failed shard task (a corrupt shard index) fails the sharded sweep naming the shard; no merge.
  paper OUT="$WORK/sh" CUES=kc LAMBDAS=0 "$WORK/sh/ref.orb.kc0.h5" "$WORK/sh/query.orb.kc0.h5" >"$WORK/log" 2>&1 ||
    fail "local descriptors: $(tail -5 "$WORK/log")"
  echo corrupt >"$WORK/sh/ref.orb.kc0.bf-2-of-4.vpri"
  run paper paper-sbatch OUT="$WORK/sh" SHARDS=4 CUES=kc LAMBDAS=0 METHODS=bf PAPER_STAGES="shard rank"
  [ "$status" -ne 0 ] || fail "a sharded sweep with a failing shard succeeded: $err"
  expect_err_contains "stage shard task 2 failed: $WORK/sh/rank.orb.kc0.bf-2-of-4.tsv; log: $WORK/sh/slurm/logs/shard-2.log"
  expect_err_contains "stage rank: 1 of 1 tasks did not run"
  grep -q "not an index file" "$WORK/sh/slurm/logs/shard-2.log" || fail "the shard task's log lacks vpr-query's error"
  [ -s "$WORK/sh/rank.orb.kc0.bf-3-of-4.tsv" ] || fail "the other shards did not run"
  [ ! -e "$WORK/sh/rank.orb.kc0.bf.tsv" ] || fail "the merge ran after a failed shard"
  # A stage the cluster refuses (no such partition) is an error, not a wait.
  printf 'a x\nb y\n' >"$WORK/stages.txt"
  run "$SWEEP" --partition nosuch -d "$WORK/refused" "$WORK/stages.txt" -- -n
  expect_status 1
  expect_err_contains "sbatch refused stage a"
}

run_case "$@"
