#!/usr/bin/env bash
# CLI tests of vpr-extract (docs/vpr-extract.md) on the real images in tests/data.
. "$(dirname "$0")/lib.sh"
DATA="$VPR_SRC/tests/data"
CORRIDOR="$DATA/corridor"
UKB="$DATA/ukbench_first56/images"

# A list of the first N corridor query images in a folder of its own, with paths relative to it
# (the images are reached through a symbolic link), a comment and a blank line.
corridor_list() {
  local n=$1
  mkdir -p "$WORK/ds"
  ln -sfn "$CORRIDOR/query" "$WORK/ds/query"
  { echo "# first $n corridor queries"; echo; ls "$CORRIDOR/query" | head -n "$n" | sed 's|^|query/|'; } >"$WORK/ds/list.txt"
  echo "$WORK/ds/list.txt"
}

case_help() {
  run vpr-extract --help
  expect_status 0
  for opt in --list --descriptor --detector --max-features --fast-threshold --skip-unreadable --output; do
    expect_out_contains "$opt"
  done
}

case_bad_option() {
  run vpr-extract --descriptor orb --bogus "$UKB/ukbench00000.jpg"
  expect_status 2
  expect_no_stdout
  expect_err_contains "vpr-extract: error:"
  run vpr-extract --descriptor surf -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg"
  expect_status 2
  expect_err_contains "unknown descriptor 'surf'"
  run vpr-extract --descriptor brief:bits=300 -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg"
  expect_status 2
  expect_err_contains "128, 256 or 512"
  run vpr-extract --descriptor akaze --detector fast -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg"
  expect_status 2
  [ ! -e "$WORK/x.vprs" ] || fail "output written despite a usage error"
}

case_missing_inputs() {
  run vpr-extract -o "$WORK/x.vprs"
  expect_status 2
  expect_err_contains "no images given"
  run vpr-extract --list "$WORK/nope.txt" -o "$WORK/x.vprs"
  expect_status 2
  expect_err_contains "$WORK/nope.txt: no such image list"
  run vpr-extract -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg" "$WORK/missing.png"
  expect_status 1
  expect_err_contains "$WORK/missing.png: cannot open"
  [ ! -e "$WORK/x.vprs" ] || fail "a failed run left its output"
}

case_corrupt_image() {
  head -c 3000 "$UKB/ukbench00001.jpg" >"$WORK/cut.jpg"
  printf 'this is not an image' >"$WORK/text.png"
  run vpr-extract -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg" "$WORK/text.png"
  expect_status 1
  expect_err_contains "$WORK/text.png: not a readable image"
  [ ! -e "$WORK/x.vprs" ] || fail "a failed run left its output"
  run vpr-extract --skip-unreadable -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg" "$WORK/text.png" "$UKB/ukbench00002.jpg"
  expect_status 0
  expect_err_contains "warning: skipping $WORK/text.png: not a readable image"
  vpr-inspect --dump "$WORK/x.vprs" >"$WORK/dump" || fail "dump"
  [ "$(grep -c '^{"id":' "$WORK/dump")" -eq 2 ] || fail "expected 2 records"
  grep -q '"id":2,"name":"'"$UKB"'/ukbench00002.jpg"' "$WORK/dump" || fail "ids are not input positions"
  vpr-inspect "$WORK/x.vprs" | grep -q "text.png" || fail "skipped image not in the history"
}

case_list_file() {
  local list
  list=$(corridor_list 5)
  run vpr-extract --list "$list" -o "$WORK/c.vprs"
  expect_status 0
  vpr-inspect --dump "$WORK/c.vprs" >"$WORK/dump"
  [ "$(grep -c '"name":"query/' "$WORK/dump")" -eq 5 ] || fail "names are not the list's paths as written"
  grep -q '"name":"query/0000000.jpg","width":160,"height":120' "$WORK/dump" || fail "first record: $(sed -n 2p "$WORK/dump" | head -c 200)"
  # The same list from stdin, read relative to the current folder.
  (cd "$WORK/ds" && grep -v '^#' list.txt | vpr-extract --list - -o "$WORK/d.vprs") || fail "--list -"
  vpr-inspect --dump "$WORK/d.vprs" | tail -n +2 >"$WORK/d1"
  tail -n +2 "$WORK/dump" >"$WORK/d0"
  cmp -s "$WORK/d0" "$WORK/d1" || fail "--list - gave other records"
}

case_every_descriptor() {
  local spec bits
  for pair in orb:256 brisk:512 akaze:486 brief:256 brief:bits=128:128 brief:bits=512:512 freak:512 ldahash:128 ldahash:variant=dif:128 binboost:64; do
    bits=${pair##*:}
    spec=${pair%:*}
    run vpr-extract --descriptor "$spec" -n 500 -o "$WORK/$spec.h5" "$UKB/ukbench00040.jpg" "$UKB/ukbench00041.jpg"
    expect_status 0
    vpr-inspect --summary --json "$WORK/$spec.h5" >"$WORK/s.json" || fail "$spec: summary"
    "${VPR_PYTHON:-python3}" - "$WORK/s.json" "$bits" "$spec" <<'PY' || fail "$spec: unexpected summary: $(cat "$WORK/s.json")"
import json, sys
s = json.load(open(sys.argv[1])); bits = int(sys.argv[2]); spec = sys.argv[3]
assert s["descriptor"]["bits"] == bits, s["descriptor"]
assert s["images"] == 2
assert 200 <= s["keypoints_per_image"]["min"] <= 500, s["keypoints_per_image"]
assert s["keypoints_per_image"]["max"] == 500, s["keypoints_per_image"]
# Balanced bits: a median near one half, and no bit stuck (BRIEF, FREAK, LDAHash and BinBoost are ours to get right).
assert 0.3 <= s["ones_fraction"]["median"] <= 0.7, s["ones_fraction"]
if spec.startswith(("brief", "freak", "ldahash", "binboost")):
    assert s["constant_bits"] == 0, s
PY
  done
}

case_pipe_to_inspect() {
  vpr-extract "$UKB/ukbench00000.jpg" "$UKB/ukbench00001.jpg" | vpr-inspect --check - >"$WORK/res" || fail "pipe"
  grep -q "stdin: ok: 2 images, 2000 descriptors of 256 bits (stream 1.1)" "$WORK/res" || fail "got: $(cat "$WORK/res")"
}

case_deterministic_any_threads() {
  local list
  list=$(corridor_list 24)
  vpr-extract --no-history -t 1 --list "$list" -o "$WORK/t1.vprs" -q || fail "t1"
  vpr-extract --no-history -t 2 --list "$list" -o "$WORK/t2.vprs" -q || fail "t2"
  vpr-extract --no-history -t 7 --list "$list" -o "$WORK/t7.vprs" -q || fail "t7"
  cmp -s "$WORK/t1.vprs" "$WORK/t2.vprs" || fail "-t 1 and -t 2 differ"
  cmp -s "$WORK/t1.vprs" "$WORK/t7.vprs" || fail "-t 1 and -t 7 differ"
  vpr-extract --no-history --descriptor freak -t 2 --list "$list" -o "$WORK/f2.h5" -q || fail "f2"
  vpr-extract --no-history --descriptor freak -t 1 --list "$list" -o "$WORK/f1.h5" -q || fail "f1"
  cmp -s "$WORK/f1.h5" "$WORK/f2.h5" || fail "HDF5 output differs between -t 1 and -t 2"
}

case_fewer_keypoints_summary() {
  run vpr-extract -n 100000 -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg" "$CORRIDOR/query/0000000.jpg"
  expect_status 0
  expect_err_contains "2 images"
  expect_err_contains "2 gave fewer than 100000 keypoints"
  run vpr-extract -q -n 100000 -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg"
  expect_status 0
  [ -z "$err" ] || fail "-q still printed: $err"
}

case_history() {
  vpr-extract --descriptor brief:bits=512 --fast-threshold 15 -o "$WORK/h.vprs" "$UKB/ukbench00003.jpg" -q || fail "run"
  run vpr-inspect "$WORK/h.vprs"
  expect_out_contains '"program": "vpr-extract"'
  expect_out_contains '"fast_threshold": 15'
  expect_out_contains '"descriptor_spec": "brief:bits=512"'
  vpr-extract --no-history -o "$WORK/n.vprs" "$UKB/ukbench00003.jpg" -q || fail "run"
  vpr-inspect "$WORK/n.vprs" | grep -q '"history": \[\]' || fail "--no-history left an entry"
}

run_case "$@"
