#!/usr/bin/env bash
# CLI tests of hostile text input (docs/reliability.md): every text reader streams its
# input with a line limit, every name goes through the one validator, names are unique within a
# descriptor set, and rankings refuse a reference ranked twice for one query.
. "$(dirname "$0")/lib.sh"
PY=${VPR_PYTHON:-python3}
[ -n "$PY" ] || PY=python3
SET="$EXAMPLES/valid/orb256.vprs"  # images/0000.png ... images/0002.png

# bounded CMD...: runs CMD, expects exit 1 and the line-limit message within 2 s and 64 MB of
# resident memory (a whole-input reader would take the 100 MB line or grow on /dev/zero until killed);
# the memory bound is not checked in a sanitizer build (lib.sh, sanitized).
bounded() {
  local t0 t1 rss
  t0=$(date +%s%N)
  /usr/bin/time -f '%M' -o "$WORK/rss" timeout 20 "$@" >"$WORK/stdout" 2>"$WORK/stderr" </dev/null
  status=$?
  t1=$(date +%s%N)
  err=$(cat "$WORK/stderr")
  rss=$(tail -n 1 "$WORK/rss")
  expect_status 1
  grep -qF "the line is longer than" "$WORK/stderr" || fail "$*: no line-limit message: $err"
  [ $(((t1 - t0) / 1000000)) -lt 2000 ] || fail "$*: took $(((t1 - t0) / 1000000)) ms"
  sanitized "$1" || [ "$rss" -lt 65536 ] || fail "$*: $rss kB resident"
}

# A 100 MB file of one line, and /dev/zero: every text reader.
case_unbounded_lines() {
  head -c 100000000 /dev/zero | tr '\0' 'a' >"$WORK/long"
  printf 'q\tr\n' >"$WORK/gt.tsv"
  printf '# query\trank\treference\tscore\nq\t0\tr\t1\n' >"$WORK/r.tsv"
  local input
  for input in /dev/zero "$WORK/long"; do
    bounded vpr-evaluate -g "$input" "$WORK/r.tsv"
    expect_err_contains "vpr-evaluate: error: $input: line 1: the line is longer than 1048576 bytes"
    bounded vpr-evaluate -g "$WORK/gt.tsv" "$input"
    expect_err_contains "$input: line 1: the line is longer than 1048576 bytes"
    local form
    for form in pairs groups holidays zubud kitti-poses; do
      bounded vpr-groundtruth "$form" "$input" -o "$WORK/x.tsv"
      expect_err_contains "$input: line 1:"
    done
    bounded vpr-groundtruth pairs "$WORK/gt.tsv" --query-names "$input" --reference-names "$WORK/gt.tsv" -o "$WORK/x.tsv"
    bounded vpr-extract --list "$input" -o "$WORK/x.vprs"
    expect_err_contains "vpr-extract: error: $input: line 1: the line is longer"
    bounded vpr-augment --cue "column:v,table=$input,intervals=2,min=0,max=1" "$SET" -o "$WORK/x.vprs"
    bounded vpr-index -m "bow:vocabulary=$input" "$SET" -o "$WORK/x.vpri"
  done
  # An Oxford gt_files folder whose query file is one endless line.
  mkdir -p "$WORK/gt_files"
  cp "$WORK/long" "$WORK/gt_files/all_souls_1_query.txt"
  bounded vpr-groundtruth oxford "$WORK/gt_files" -o "$WORK/x.tsv"
  expect_err_contains "all_souls_1_query.txt: line 1:"
  # A text descriptor set line past its 8 MiB limit.
  { head -n 1 "$EXAMPLES/valid/orb256.jsonl"; printf '{"name":"'; cat "$WORK/long"; } >"$WORK/long.jsonl"
  bounded vpr-inspect --check "$WORK/long.jsonl"
  expect_err_contains "long.jsonl: line 2: the line is longer than 8388608 bytes"
  [ ! -e "$WORK/x.tsv" ] && [ ! -e "$WORK/x.vprs" ] && [ ! -e "$WORK/x.vpri" ] || fail "a failed run left its output"
}

# Names that are not UTF-8, hold control bytes or are too long are refused where they enter.
case_invalid_names() {
  run vpr-extract --no-history "$(printf 'a\377.png')" -o "$WORK/x.vprs"
  expect_status 2
  expect_err_contains "vpr-extract: error: image argument 1 'a\\xFF.png' is not valid UTF-8"
  printf 'images/a.png\nimages/b\377.png\n' >"$WORK/list.txt"
  run vpr-extract --list "$WORK/list.txt" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$WORK/list.txt: line 2: image name 'images/b\\xFF.png' is not valid UTF-8"
  printf 'images/%05000d.png\n' 1 >"$WORK/list.txt"
  run vpr-extract --list "$WORK/list.txt" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$WORK/list.txt: line 1: image name"
  expect_err_contains "is longer than 4096 bytes"
  printf 'q\377\tr\n' >"$WORK/gt.tsv"
  run vpr-groundtruth pairs "$WORK/gt.tsv" -o "$WORK/x.tsv"
  expect_status 1
  expect_err_contains "$WORK/gt.tsv: line 1: image name 'q\\xFF' is not valid UTF-8"
  printf 'image\tv\nimages/0000.png\t1\nimages/\377x.png\t2\n' >"$WORK/t.tsv"
  run vpr-augment --cue "column:v,table=$WORK/t.tsv,intervals=2,min=0,max=2" "$SET" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$WORK/t.tsv: line 3: key (image name) 'images/\\xFFx.png' is not valid UTF-8"
  [ ! -e "$WORK/x.vprs" ] && [ ! -e "$WORK/x.tsv" ] || fail "a failed run left its output"
}

# A descriptor set whose names repeat: every reader relying on names refuses it with one message.
case_duplicate_names() {
  vpr-inspect --dump "$SET" -o "$WORK/d.jsonl" || fail "dump"
  "$PY" - "$WORK/d.jsonl" <<'PYEOF' || fail "editing the dump"
import json, sys
lines = open(sys.argv[1]).read().splitlines()
rec = json.loads(lines[2]); rec["name"] = "images/0000.png"; lines[2] = json.dumps(rec)
open(sys.argv[1], "w").write("\n".join(lines) + "\n")
PYEOF
  vpr-inspect --from-text "$WORK/d.jsonl" -o "$WORK/dup.vprs" || fail "from-text"
  local msg="$WORK/dup.vprs: record 1: image name 'images/0000.png' was already used ($WORK/dup.vprs: record 0)"
  run vpr-inspect --check "$WORK/dup.vprs"
  expect_status 1
  expect_err_contains "$msg"
  run vpr-query --incremental -m bf "$WORK/dup.vprs" -o "$WORK/x.tsv"
  expect_status 1
  expect_err_contains "$msg"
  run vpr-index -m bf "$WORK/dup.vprs" -o "$WORK/x.vpri"
  expect_status 1
  expect_err_contains "$msg"
  vpr-index -q -m bf "$SET" -o "$WORK/db.vpri" || fail "index"
  run vpr-query -i "$WORK/db.vpri" "$WORK/dup.vprs" -o "$WORK/x.tsv"
  expect_status 1
  expect_err_contains "$msg"
  [ ! -e "$WORK/x.tsv" ] && [ ! -e "$WORK/x.vpri" ] || fail "a failed run left its output"
}

# formats/ranking.md 1.1: a reference ranked twice is refused; other systems' four columns evaluate.
case_rankings() {
  printf '# query\trank\treference\tscore\tmatches\tseconds\nq\t0\tr\t2\t2\t0\nq\t1\tr\t1\t1\t0\n' >"$WORK/d.tsv"
  printf 'q\tr\n' >"$WORK/g.tsv"
  run vpr-evaluate -g "$WORK/g.tsv" "$WORK/d.tsv" --format table
  expect_status 1
  expect_err_contains "vpr-evaluate: error: $WORK/d.tsv: line 3: reference 'r' already ranked at line 2"
  printf '# query\trank\treference\tscore\nq\t0\tx\t0.9\nq\t1\tr\t0.5\n' >"$WORK/o.tsv"
  run vpr-evaluate -g "$WORK/g.tsv" "$WORK/o.tsv" -o "$WORK/m.json"
  expect_status 0
  "$PY" - "$WORK/m.json" <<'PYEOF' || fail "the four-column ranking's metrics"
import json, sys
m = json.load(open(sys.argv[1]))["rankings"][0]
assert abs(m["map_step"] - 0.5) < 1e-9 and m["mean_seconds_per_image"] is None, m
PYEOF
  printf '# query\trank\treference\tscore\tmatches\tseconds\nq\t0\tr\t1\0zz\t1\t0\n' >"$WORK/n.tsv"
  run vpr-evaluate -g "$WORK/g.tsv" "$WORK/n.tsv"
  expect_status 1
  expect_err_contains "$WORK/n.tsv: line 2: score '1\\0zz' is not a finite number"
}

run_case "$@"
