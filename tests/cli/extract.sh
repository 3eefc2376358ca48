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
  expect_err_contains "brief: bits=300: is not one of 128, 256, 512"
  run vpr-extract --descriptor orb:bits=256 -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg"
  expect_status 2
  expect_err_contains "--descriptor 'orb:bits=256': orb: unknown parameter 'bits' (it takes no parameters)"
  run vpr-extract --descriptor ldahash:variant=pca -o "$WORK/x.vprs" "$UKB/ukbench00000.jpg"
  expect_status 2
  expect_err_contains "ldahash: variant=pca: is not one of lda, dif"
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

# A grey PNG of W x H (random pixels, seeded), or with "huge" the real 389 KB PNG of 20000 x 20000.
make_png() {
  "${VPR_PYTHON:-python3}" - "$@" <<'PY' || fail "make_png $*"
import random, struct, sys, zlib
out, w, h = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
random.seed(w * 1000 + h)
c = zlib.compressobj(9)
if w * h > 10**7:
    row = bytes(w + 1)
    idat = b"".join(c.compress(row) for _ in range(h)) + c.flush()
else:
    idat = c.compress(b"".join(b"\0" + bytes(random.randrange(256) for _ in range(w)) for _ in range(h))) + c.flush()
open(out, "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) +
                      chunk(b"IDAT", idat) + chunk(b"IEND", b""))
PY
}

case_damaged_images() {
  local jpg="$CORRIDOR/query/0000000.jpg" size
  size=$(stat -c %s "$jpg")
  head -c $((size / 2)) "$jpg" >"$WORK/half.jpg"
  head -c $((size - 2)) "$jpg" >"$WORK/noeoi.jpg"
  head -c 700 "$UKB/../../opencv_graf_homography/graf1.png" >"$WORK/cut.png"
  for f in half.jpg noeoi.jpg; do
    run vpr-extract -o "$WORK/x.vprs" "$WORK/$f"
    expect_status 1
    expect_err_contains "vpr-extract: error: $WORK/$f: damaged JPEG image: truncated"
    grep -q "Premature end" "$WORK/stderr" && fail "libjpeg printed on stderr: $err"
    [ ! -e "$WORK/x.vprs" ] || fail "a failed run left its output"
  done
  run vpr-extract -o "$WORK/x.vprs" "$WORK/cut.png"
  expect_status 1
  expect_err_contains "$WORK/cut.png: damaged PNG image: truncated"
  # The pixel cap, from the header of a 389 KB PNG of 20000 x 20000, in well under a second.
  make_png "$WORK/huge.png" 20000 20000
  local t0 t1
  t0=$(date +%s%N)
  run vpr-extract -o "$WORK/x.vprs" "$WORK/huge.png"
  t1=$(date +%s%N)
  expect_status 1
  expect_err_contains "$WORK/huge.png: 20000 x 20000 pixels (400000000) is more than the cap of 100000000 pixels (--max-pixels)"
  [ $(((t1 - t0) / 1000000)) -lt 1000 ] || fail "the pixel cap took $(((t1 - t0) / 1000000)) ms"
  run vpr-extract --max-pixels 1000 -o "$WORK/x.vprs" "$jpg"
  expect_status 1
  expect_err_contains "is more than the cap of 1000 pixels"
  run vpr-extract --max-pixels -1 -o "$WORK/x.vprs" "$jpg"
  expect_status 2
  expect_err_contains "--max-pixels"
  run vpr-extract -o "$WORK/x.vprs" /dev/zero
  expect_status 1
  expect_err_contains "/dev/zero: not a readable image"
  # Skipped and recorded with --skip-unreadable; the good image is still extracted.
  run vpr-extract --skip-unreadable -o "$WORK/x.vprs" "$WORK/half.jpg" "$jpg" "$WORK/huge.png" "$WORK/cut.png"
  expect_status 0
  expect_err_contains "warning: skipping $WORK/half.jpg: damaged JPEG image"
  expect_err_contains "warning: skipping $WORK/huge.png: 20000 x 20000"
  vpr-inspect --dump "$WORK/x.vprs" >"$WORK/dump" || fail "dump"
  [ "$(grep -c '^{"id":' "$WORK/dump")" -eq 1 ] || fail "expected 1 record"
}

case_tiny_images() {
  local n spec
  for n in 1 3 20; do make_png "$WORK/t$n.png" "$n" "$n"; done
  make_png "$WORK/t1x300.png" 1 300
  for spec in orb brisk akaze brief freak ldahash binboost; do
    run vpr-extract -d "$spec" -o "$WORK/t.vprs" "$WORK/t1.png" "$WORK/t3.png" "$WORK/t20.png" "$WORK/t1x300.png"
    expect_status 0
    expect_err_contains "vpr-extract: 4 images, "
    # The detectors that cannot run on them give none (SIFT, behind ldahash, finds a few in 20 x 20).
    [ "$spec" = ldahash ] || expect_err_contains "4 images, 0 descriptors"
    grep -q "OpenCV\|Assertion" "$WORK/stderr" && fail "$spec: a library message: $err"
  done
}

run_case "$@"
