#!/usr/bin/env bash
# CLI tests of vpr-augment (docs/vpr-augment.md) on the real corridor images in tests/data.
. "$(dirname "$0")/lib.sh"
CORRIDOR="$VPR_SRC/tests/data/corridor"
PY=${VPR_PYTHON:-python3}

# ORB descriptors of the first N corridor queries (names "query/0000000.jpg", ...), in $WORK/q<N>.vprs.
corridor_set() {
  local n=$1
  if [ ! -f "$WORK/q$n.vprs" ]; then
    mkdir -p "$WORK/ds"
    ln -sfn "$CORRIDOR/query" "$WORK/ds/query"
    ls "$CORRIDOR/query" | head -n "$n" | sed 's|^|query/|' >"$WORK/ds/list$n.txt"
    vpr-extract -q --no-history --list "$WORK/ds/list$n.txt" -o "$WORK/q$n.vprs" || fail "extract"
  fi
  echo "$WORK/q$n.vprs"
}

# label maps $WORK/labels/<stem>.png for the first N corridor queries: 160 x 120, 8-bit, class =
# column / 20 (0..7), or of another size with "small".
label_maps() {
  local n=$1 size=${2:-full}
  mkdir -p "$WORK/labels"
  "$PY" - "$WORK/labels" "$n" "$size" <<'PY' || fail "label maps"
import struct, sys, zlib
out, n, size = sys.argv[1], int(sys.argv[2]), sys.argv[3]
w, h = (160, 120) if size == "full" else (80, 60)
def chunk(tag, data):
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
rows = b"".join(b"\0" + bytes(x * 160 // w // 20 for x in range(w)) for _ in range(h))
png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)) +
       chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))
for i in range(n):
    open("%s/%07d.png" % (out, i), "wb").write(png)
PY
}

case_help() {
  run vpr-augment --help
  expect_status 0
  for opt in --cue --weight --mode --out-of-range --output --output-format --threads --no-history; do
    expect_out_contains "$opt"
  done
  expect_out_contains "kc:UxV"
}

case_bad_option() {
  local set
  set=$(corridor_set 2)
  run vpr-augment --cue kc:9x9 --bogus "$set"
  expect_status 2
  expect_no_stdout
  expect_err_contains "vpr-augment: error:"
  run vpr-augment "$set" -o "$WORK/x.vprs"
  expect_status 2
  expect_err_contains "--cue is required"
  run vpr-augment --cue kc:9 "$set" -o "$WORK/x.vprs"
  expect_status 2
  expect_no_stdout
  expect_err_contains "vpr-augment: error: --cue 'kc:9': kc:9: expected UxV"
  run vpr-augment --cue surf:3 "$set" -o "$WORK/x.vprs"
  expect_status 2
  expect_err_contains "unknown cue 'surf'"
  run vpr-augment --cue kc:9x9 --mode fast "$set" -o "$WORK/x.vprs"
  expect_status 2
  run vpr-augment --cue kc:9x9 --cue kc:5x5 "$set" -o "$WORK/x.vprs"
  expect_status 2
  expect_err_contains "cue 'kc' is asked for twice"
  [ ! -e "$WORK/x.vprs" ] || fail "output written despite a usage error"
}

case_missing_file() {
  run vpr-augment --cue kc:9x9 "$WORK/nope.vprs" -o "$WORK/x.vprs"
  expect_status 1
  expect_no_stdout
  expect_err_contains "vpr-augment: error: $WORK/nope.vprs: cannot open"
  # A missing label map names the map and the image; no output is left behind.
  local set
  set=$(corridor_set 3)
  run vpr-augment --cue "label:8,map=$WORK/nolabels/{stem}.png" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$set: record 0 (image 'query/0000000.jpg'): label: $WORK/nolabels/0000000.png: cannot open"
  # A missing table.
  run vpr-augment --cue "column:east,table=$WORK/gps.tsv,intervals=4,min=0,max=1" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$WORK/gps.tsv: cannot open"
  [ ! -e "$WORK/x.vprs" ] || fail "a failed run left its output"
}

case_pipe() {
  corridor_set 4 >/dev/null || fail "extract"
  (cd "$WORK/ds" && vpr-extract -q --list list4.txt | vpr-augment -q --cue kc:9x9,weight=16 - | vpr-inspect --check -) \
    >"$WORK/res" || fail "pipe"
  grep -q "stdin: ok: 4 images, [0-9]* descriptors of 512 bits (stream 1.1)" "$WORK/res" || fail "got: $(cat "$WORK/res")"
  # The default input is stdin too, and HDF5 arrives through it as well.
  vpr-inspect -q -o "$WORK/q4.h5" "$WORK/q4.vprs" || fail "to h5"
  vpr-augment -q --cue kc:5x3 --mode weighted <"$WORK/q4.h5" | vpr-inspect --summary --json - >"$WORK/s.json" || fail "h5 pipe"
  "$PY" - "$WORK/s.json" <<'PY' || fail "weighted summary: $(cat "$WORK/s.json")"
import json, sys
s = json.load(open(sys.argv[1]))
assert s["descriptor"] == {"type": "orb", "bits": 256, "base_bits": 256}, s["descriptor"]
assert s["cue_bits"] == 6 and s["augmented_bits"] == 262, s
c = s["cues"][0]
assert (c["name"], c["spec"], c["bits"], c["weight"], c["mode"], c["offset"]) == ("kc", "kc:5x3,weight=1,mode=weighted", 6, 1, "weighted", 0), c
PY
}

case_truncated() {
  local set size
  set=$(corridor_set 6)
  size=$(stat -c %s "$set")
  head -c $((size * 2 / 3)) "$set" >"$WORK/cut.vprs"
  run vpr-augment --cue kc:9x9 "$WORK/cut.vprs" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "truncated"
  [ ! -e "$WORK/x.vprs" ] || fail "a truncated input left an output"
  # Through a pipe, both ways: the downstream reader sees the cut too.
  set +o pipefail
  head -c $((size * 2 / 3)) "$set" | vpr-augment -q --cue kc:9x9 - 2>"$WORK/e1" | vpr-inspect --check - 2>"$WORK/e2" && fail "accepted"
  set -o pipefail
  grep -q "vpr-augment: error: stdin: truncated" "$WORK/e1" || fail "augment: $(cat "$WORK/e1")"
  grep -q "truncated" "$WORK/e2" || fail "inspect: $(cat "$WORK/e2")"
}

case_cue_already_there() {
  local set
  set=$(corridor_set 3)
  vpr-augment -q --cue kc:9x9 --weight 4 "$set" -o "$WORK/kc.vprs" || fail "first"
  run vpr-augment --cue kc:5x5 "$WORK/kc.vprs" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "vpr-augment: error: $WORK/kc.vprs: cue 'kc' is already in the set (kc:9x9,weight=4, 16 bits, weight 4, append)"
  [ ! -e "$WORK/x.vprs" ] || fail "output written"
  # Under another name it adds to the layout, after the existing bits.
  run vpr-augment --cue kc:5x5,name=kc5 --weight 2 "$WORK/kc.vprs" -o "$WORK/x.vprs"
  expect_status 0
  run vpr-inspect --summary "$WORK/x.vprs"
  expect_out_contains "descriptor:          orb, 336 bits stored (256 base), 336 augmented"
  expect_out_contains "kc:9x9,weight=4: 16 bits, weight 4, append at bit 256"
  expect_out_contains "kc:5x5,name=kc5,weight=2: 8 bits, weight 2, append at bit 320"
}

case_summary_real() {
  local set
  set=$(corridor_set 111)
  run vpr-augment --cue kc:9x9 --weight 16 "$set" -o "$WORK/kc16.h5"
  expect_status 0
  expect_err_contains "111 images"
  expect_err_contains "augmented length 512 bits (10% threshold 51.2)"
  run vpr-inspect --summary "$WORK/kc16.h5"
  expect_status 0
  expect_out_contains "descriptor:          orb, 512 bits stored (256 base), 512 augmented"
  expect_out_contains "cues:                kc:9x9,weight=16: 16 bits, weight 16, append at bit 256"
  expect_out_contains "images:              111"
  vpr-inspect --summary --json "$WORK/kc16.h5" >"$WORK/s.json" || fail "json"
  vpr-inspect --dump "$WORK/kc16.h5" >"$WORK/kc16.jsonl" || fail "dump"
  vpr-inspect --dump "$set" >"$WORK/q.jsonl" || fail "dump"
  "$PY" - "$WORK/s.json" "$WORK/kc16.jsonl" "$WORK/q.jsonl" <<'PY' || fail "unexpected summary or bits: $(cat "$WORK/s.json")"
import json, struct, sys
f32 = lambda v: struct.unpack("<f", struct.pack("<f", v))[0]  # the stored float exactly
s = json.load(open(sys.argv[1]))
assert s["descriptor"] == {"type": "orb", "bits": 512, "base_bits": 256}, s["descriptor"]
assert s["augmented_bits"] == 512 and s["cue_bits"] == 0 and s["images"] == 111
assert s["cues"] == [{"name": "kc", "spec": "kc:9x9,weight=16", "bits": 16, "weight": 16, "mode": "append",
                      "offset": 256, "params": {"u": 9, "v": 9}}], s["cues"]
aug = [json.loads(l) for l in open(sys.argv[2])][1:-1]
base = [json.loads(l) for l in open(sys.argv[3])][1:-1]
assert len(aug) == len(base) == 111
ones, n = [0] * 16, 0
for a, b in zip(aug, base):
    assert a["keypoints"] == b["keypoints"] and a["name"] == b["name"]
    for da, db, (x, y, *_) in zip(a["descriptors"], b["descriptors"], a["keypoints"]):
        va, vb = int.from_bytes(bytes.fromhex(da), "little"), int.from_bytes(bytes.fromhex(db), "little")
        assert va & ((1 << 256) - 1) == vb, "base bits changed"
        cue = [(va >> (256 + 16 * k)) & 0xFFFF for k in range(16)]
        assert len(set(cue)) == 1, "copies differ"
        # <b_v, b_u> with b_i = [c > (i+1)/9], c_v = y/120, c_u = x/160 (exact: y*9 > (i+1)*120).
        x, y = f32(x), f32(y)
        want = sum(1 << i for i in range(8) if y * 9 > (i + 1) * 120) | sum(1 << (8 + i) for i in range(8) if x * 9 > (i + 1) * 160)
        assert cue[0] == want, (x, y, bin(cue[0]), bin(want))
        ones = [o + ((cue[0] >> i) & 1) for i, o in enumerate(ones)]
        n += 1
# ORB keeps 31 px from the border of a 160 x 120 image: the first u and v bits are always set, the last never.
f = [o / n for o in ones]
assert f[0] == 1.0 and f[8] == 1.0 and f[7] == 0.0 and f[15] == 0.0, f
assert 0.2 < f[4] < 0.8 and 0.2 < f[12] < 0.8, f
PY
  # Weighted mode: the same augmented length from one stored copy.
  vpr-augment -q --cue kc:9x9 --weight 16 --mode weighted "$set" -o "$WORK/w16.vprs" || fail "weighted"
  run vpr-inspect --summary "$WORK/w16.vprs"
  expect_out_contains "descriptor:          orb, 256 bits stored (256 base), 512 augmented"
  expect_out_contains "kc:9x9,weight=16,mode=weighted: 16 bits, weight 16, weighted at bit 0"
  expect_out_contains "cue bits:            16"
}

case_label_map() {
  local set
  set=$(corridor_set 3)
  label_maps 3
  run vpr-augment --cue "label:8,map=$WORK/labels/{stem}.png,weight=4" "$set" -o "$WORK/l.jsonl"
  expect_status 0
  "$PY" - "$WORK/l.jsonl" <<'PY' || fail "label cue"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
h = lines[0]["header"]
assert h["cue_values"] == ["label"] and h["descriptor"]["bits"] == 256 + 4 * 8, h
for rec in lines[1:-1]:
    for (x, y, *_), (label,), hexd in zip(rec["keypoints"], rec["cue_values"], rec["descriptors"]):
        assert label == min(159, int(x + 0.5)) // 20, (x, label)
        bits = int.from_bytes(bytes.fromhex(hexd), "little")
        for copy in range(4):
            assert (bits >> (256 + 8 * copy)) & 0xFF == 1 << int(label), (x, label, hex(bits >> 256))
PY
  # A label >= N: exit 1 naming the image and keypoint, or clamped and counted.
  run vpr-augment --cue "label:4,map=$WORK/labels/{stem}.png" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "(image 'query/0000000.jpg'): keypoint "
  expect_err_contains " is not below 4 (--out-of-range clamp clamps it)"
  [ ! -e "$WORK/x.vprs" ] || fail "output written"
  run vpr-augment --cue "label:4,map=$WORK/labels/{stem}.png" --out-of-range clamp "$set" -o "$WORK/x.vprs"
  expect_status 0
  expect_err_contains "warning: out-of-range values clamped: label: "
  # Maps of the wrong size.
  rm -rf "$WORK/labels"
  label_maps 3 small
  run vpr-augment --cue "label:8,map=$WORK/labels/{stem}.png" "$set" -o "$WORK/y.vprs"
  expect_status 1
  expect_err_contains "label: $WORK/labels/0000000.png: the map is 80x60 pixels, the image 160x120"
}

case_column_table() {
  local set
  set=$(corridor_set 3)
  printf 'image\teast\tnorth\nquery/0000000.jpg\t0.5\t10\nquery/0000001.jpg\t1.5\t20\nquery/0000002.jpg\t3.9\t30\n' >"$WORK/gps.tsv"
  run vpr-augment --cue "column:east+north,table=$WORK/gps.tsv,intervals=4x3,min=0x0,max=4x40,mode=weighted,weight=8" \
    "$set" -o "$WORK/c.jsonl"
  expect_status 0
  "$PY" - "$WORK/c.jsonl" <<'PY' || fail "column cue"
import json, sys
lines = [json.loads(l) for l in open(sys.argv[1])]
h = lines[0]["header"]
assert h["cue_bits"] == 3 + 2 and h["cues"][0]["params"]["columns"] == ["east", "north"], h
# east: 3 bits at 0..2, north: 2 bits at 3..4. 0.5/4 -> 0, 10/40 -> 0; 1.5/4 -> 1, 20/40 -> 1; 3.9/4 -> 3, 30/40 -> 2.
want = {"query/0000000.jpg": 0b00000, "query/0000001.jpg": 0b01001, "query/0000002.jpg": 0b11111}
for rec in lines[1:-1]:
    assert rec["cue_bits"] and all(int(b, 16) == want[rec["name"]] for b in rec["cue_bits"]), (rec["name"], rec["cue_bits"][:3])
PY
  printf 'image\teast\tnorth\nquery/0000000.jpg\t0.5\t10\nquery/0000002.jpg\t9\t30\n' >"$WORK/gps2.tsv"
  run vpr-augment --cue "column:east+north,table=$WORK/gps2.tsv,intervals=4,min=0,max=40" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "record 1 (image 'query/0000001.jpg'): column: $WORK/gps2.tsv has no row for 'query/0000001.jpg'"
  run vpr-augment --cue "column:east,table=$WORK/gps2.tsv,intervals=4,min=0,max=4,key={name}" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "has no row for '0000000.jpg' (key={name})"
}

case_deterministic_any_threads() {
  local set
  set=$(corridor_set 40)
  vpr-augment --no-history -q -t 1 --cue kc:9x9,weight=16 --cue kc:3x3,name=k3,mode=weighted "$set" -o "$WORK/t1.vprs" || fail "t1"
  vpr-augment --no-history -q -t 2 --cue kc:9x9,weight=16 --cue kc:3x3,name=k3,mode=weighted "$set" -o "$WORK/t2.vprs" || fail "t2"
  vpr-augment --no-history -q -t 7 --cue kc:9x9,weight=16 --cue kc:3x3,name=k3,mode=weighted "$set" -o "$WORK/t7.vprs" || fail "t7"
  cmp -s "$WORK/t1.vprs" "$WORK/t2.vprs" || fail "-t 1 and -t 2 differ"
  cmp -s "$WORK/t1.vprs" "$WORK/t7.vprs" || fail "-t 1 and -t 7 differ"
}

case_history() {
  local set
  set=$(corridor_set 2)
  vpr-augment -q --cue kc:9x9 --weight 16 "$set" -o "$WORK/h.vprs" || fail "run"
  run vpr-inspect "$WORK/h.vprs"
  expect_out_contains '"program": "vpr-augment"'
  expect_out_contains '"augmented_bits": 512'
  expect_out_contains '"kc:9x9,weight=16"'
  vpr-augment -q --no-history --cue kc:9x9 "$set" -o "$WORK/n.vprs" || fail "run"
  vpr-inspect "$WORK/n.vprs" | grep -q '"history": \[\]' || fail "--no-history left an entry"
}

# Label maps that are damaged, too large or a device: exit 1 naming the map, never a partial read.
case_damaged_maps() {
  local set
  set=$(corridor_set 1)
  label_maps 1
  local map="$WORK/labels/0000000.png" size
  size=$(stat -c %s "$map")
  run vpr-augment --cue "label:8,map=$map" "$set" -o "$WORK/ok.vprs"
  expect_status 0
  head -c $((size - 5)) "$map" >"$WORK/cut.png"
  run vpr-augment --cue "label:8,map=$WORK/cut.png" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$WORK/cut.png: damaged PNG image: truncated"
  [ ! -e "$WORK/x.vprs" ] || fail "output written"
  # /dev/zero as a map: refused after its first bytes, in bounded memory and time.
  run vpr-augment --cue "label:8,map=/dev/zero" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "/dev/zero: not a readable image"
  # The pixel cap applies to maps: the 160 x 120 map is over a cap of 1000 pixels.
  run vpr-augment --max-pixels 1000 --cue "label:8,map=$map" "$set" -o "$WORK/x.vprs"
  expect_status 1
  expect_err_contains "$map: 160 x 120 pixels (19200) is more than the cap of 1000 pixels (--max-pixels)"
}

run_case "$@"
