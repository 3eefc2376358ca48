#!/usr/bin/env bash
# CLI tests of what every tool shares (lib/vpr/cli/tool.cpp, docs/reliability.md): numeric options
# read with vpr::parse_number (no wrap of negatives, no octal or hex, nothing out of the option's
# range), thread counts capped at 4 per core, and a thread the system refuses to start being an
# error that unwinds (exit 1, no temporary output file left).
. "$(dirname "$0")/lib.sh"
CORRIDOR="$VPR_SRC/tests/data/corridor"
TOOLS="vpr-extract vpr-augment vpr-index vpr-query vpr-evaluate vpr-groundtruth vpr-inspect vpr-segment"

# The long names of the options of TOOL whose --help shows the value type TYPE (UINT, INT, FLOAT).
options_of() {
  "$1" --help | grep -E "^ +(-[a-zA-Z],)?--[a-z-]+ $2[= ]" | sed -E "s/^ +(-[a-zA-Z],)?(--[a-z-]+) .*/\2/"
}

# ORB descriptors of the first 20 corridor references ($WORK/ref.vprs) and their bf index.
fixtures() {
  [ -s "$WORK/db.vpri" ] && return
  mkdir -p "$WORK/ds" && ln -sfn "$CORRIDOR/ref" "$WORK/ds/ref"
  head -n 20 "$CORRIDOR/ref.txt" >"$WORK/ds/ref20.txt"
  vpr-extract -q --no-history --list "$WORK/ds/ref20.txt" -o "$WORK/ref.vprs" || fail "extract"
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "index"
}

# Every unsigned option of every tool refuses a negative value, a value past 64 bits, a real and a
# word (exit 2, the option named, nothing on stdout); -t past 32 bits is out of range too.
case_unsigned_options() {
  local tool opt count=0
  for tool in $TOOLS; do
    for opt in $(options_of "$tool" UINT); do
      count=$((count + 1))
      run "$tool" "$opt" -1
      expect_status 2
      expect_err_contains "$tool: error: $opt: -1: must not be negative"
      expect_no_stdout
      run "$tool" "$opt" 99999999999999999999
      expect_status 2
      expect_err_contains "$opt: 99999999999999999999: is out of range"
      run "$tool" "$opt" 2.5
      expect_status 2
      expect_err_contains "$opt: 2.5: is not an integer"
      run "$tool" "$opt" 0x10
      expect_status 2
      expect_err_contains "$opt: 0x10: is not a number"
    done
    run "$tool" -t 99999999999
    expect_status 2
    expect_err_contains "$tool: error: --threads: 99999999999: is out of range"
  done
  # Every tool has -t and --seed; the listing found the tools' own ones too.
  [ "$count" -ge 25 ] || fail "only $count unsigned options found in the tools' --help"
}

# Signed and real options go through the same parser: no octal, hex, nan or inf.
case_signed_and_real_options() {
  run vpr-extract --fast-threshold 1e3
  expect_status 2
  expect_err_contains "vpr-extract: error: --fast-threshold: 1e3: is not an integer"
  run vpr-query --threshold-ratio nan
  expect_status 2
  expect_err_contains "vpr-query: error: --threshold-ratio: nan: is not a finite number"
  run vpr-groundtruth --max-distance inf
  expect_status 2
  expect_err_contains "--max-distance: inf: is not a finite number"
  local tool opt
  for tool in $TOOLS; do
    for opt in $(options_of "$tool" FLOAT); do
      run "$tool" "$opt" inf
      expect_status 2
      expect_err_contains "$opt: inf: is not a finite number"
    done
  done
}

# A leading zero is decimal (CLI11 alone reads "010" as octal 8): --every 010 records 10.
case_decimal_only() {
  fixtures
  run vpr-query -q --incremental -m bf --every 010 "$WORK/ref.vprs" -o "$WORK/rank.tsv"
  expect_status 0
  grep -q '"every":10,' "$WORK/rank.tsv" || fail "--every 010 is not recorded as 10: $(grep '^#!' "$WORK/rank.tsv")"
  # --top 010: at most ten references per query, and the queries with more that scored (up to 12
  # of the 20 here) keep ten, not eight.
  run vpr-query -q -i "$WORK/db.vpri" --top 010 "$WORK/ref.vprs" -o "$WORK/rank.tsv"
  expect_status 0
  [ "$(grep -v '^#' "$WORK/rank.tsv" | cut -f1 | sort | uniq -c | awk '{print $1}' | sort -n | tail -1)" = 10 ] ||
    fail "--top 010 did not keep ten references per query"
}

# -t 100000 runs with 4 threads per core and says so once; the output equals -t 1's.
case_threads_capped() {
  fixtures
  local cap=$((4 * $(nproc)))
  run vpr-augment --no-history -t 100000 --cue kc:9x9 "$WORK/ref.vprs" -o "$WORK/a.vprs"
  expect_status 0
  expect_err_contains "vpr-augment: warning: -t 100000 is more than 4 threads per core ($(nproc) cores); using $cap"
  [ "$(grep -c warning "$WORK/stderr")" -eq 1 ] || fail "more than one warning: $err"
  vpr-augment -q --no-history -t 1 --cue kc:9x9 "$WORK/ref.vprs" -o "$WORK/a1.vprs" || fail "augment -t 1"
  cmp -s "$WORK/a.vprs" "$WORK/a1.vprs" || fail "-t 100000 and -t 1 differ"
  run vpr-query -t 100000 -i "$WORK/db.vpri" "$WORK/ref.vprs" -o "$WORK/r.tsv"
  expect_status 0
  expect_err_contains "vpr-query: warning: -t 100000 is more than 4 threads per core"
  vpr-query -q -t 1 -i "$WORK/db.vpri" "$WORK/ref.vprs" -o "$WORK/r1.tsv" || fail "query -t 1"
  cmp -s <(grep -v '^#' "$WORK/r.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/r1.tsv" | cut -f1-5) ||
    fail "-t 100000 ranks differently from -t 1"
}

# A worker thread the system cannot start (here: each thread's stack, sized by `ulimit -s`, does not
# fit in the address space `ulimit -v` leaves; this works as root, where RLIMIT_NPROC does not
# apply) is a runtime error: exit 1 naming the thread, no output and no temporary file.
case_thread_start_failure() {
  fixtures
  local tool
  # A sanitizer build reserves terabytes of address space for its shadow memory and cannot start
  # under `ulimit -v` at all: skipped there, saying so (the plain build runs it).
  if ! (ulimit -s 4000000 && ulimit -v 3000000 && vpr-augment --version) >/dev/null 2>&1; then
    echo "skipped: the tools do not start within a 3 GB address space (a sanitizer build)" >&2
    return 0
  fi
  for tool in augment query; do
    if [ "$tool" = augment ]; then
      set -- vpr-augment -t 4 --cue kc:9x9 "$WORK/ref.vprs" -o "$WORK/out/o.vprs"
    else
      set -- vpr-query -t 4 -i "$WORK/db.vpri" "$WORK/ref.vprs" -o "$WORK/out/o.vprs"
    fi
    rm -rf "$WORK/out" && mkdir -p "$WORK/out"
    (ulimit -s 4000000 && ulimit -v 3000000 && "$@") >"$WORK/stdout" 2>"$WORK/stderr" </dev/null
    status=$? err=$(cat "$WORK/stderr")
    expect_status 1
    expect_err_contains "vpr-$tool: error: cannot start worker thread"
    [ -z "$(ls -A "$WORK/out")" ] || fail "vpr-$tool left $(ls -A "$WORK/out")"
  done
}

run_case "$@"
