#!/usr/bin/env bash
# CLI tests of deeply nested JSON (docs/reliability.md, "Nesting"): every JSON a tool reads (a
# ranking's metadata, a descriptor set's header in all three encodings, an index file's header) is
# refused past 128 levels of nesting (129 for the text preamble and the index header, which hold a
# set's header one level down) with exit 1 and a message naming the file, instead of a stack
# overflow (300 KB of '[' crashed every door); the failed run leaves no output and no temporary file.
. "$(dirname "$0")/lib.sh"
PY=${VPR_PYTHON:-python3}
[ -n "$PY" ] || PY=python3
SET="$EXAMPLES/valid/orb256.vprs"  # images/0000.png ... images/0002.png
DEPTH=150000                         # 300 KB of brackets: far past the 8 MiB stack of a recursion per level
DEEP='JSON nested deeper than'

# refused FILE CMD...: runs CMD with an output folder $WORK/out, expects exit 1 (no crash), the
# nesting message naming FILE, and nothing left in the folder.
refused() {
  local file=$1
  shift
  rm -rf "$WORK/out" && mkdir "$WORK/out"
  run "$@"
  expect_status 1
  expect_err_contains "$file"
  expect_err_contains "$DEEP"
  case "$err" in *crashed*) fail "$*: reported as a crash: $err" ;; esac
  [ -z "$(ls -A "$WORK/out")" ] || fail "$*: left $(ls -A "$WORK/out")"
}

# deep_sets DEPTH NAME: writes $WORK/NAME.jsonl, NAME.vprs and NAME.vpri (valid checksums) from the
# valid examples, each with a value nested DEPTH levels deep in the header's extractor object (the
# header: DEPTH + 2 levels; and NAME.h5 if h5py is there).
deep_sets() {
  [ -e "$WORK/good.vpri" ] || vpr-index -q -m bf "$SET" -o "$WORK/good.vpri" || fail "cannot build the index"
  "$PY" - "$EXAMPLES/valid" "$WORK" "$1" "$2" <<'PYEOF' || fail "cannot write the deep inputs"
import struct, sys, zlib
valid, work, depth, stem = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[2] + "/" + sys.argv[4]
# Inside the extractor object, which readers keep (and copy) as JSON.
deep = b'"extractor":{"deep":' + b"[" * depth + b"]" * depth + b","

def with_deep(header):
    assert header.count(b'"extractor":{') == 1
    return header.replace(b'"extractor":{', deep)

# Text: the header is the preamble line's "header" object.
lines = open(valid + "/orb256.jsonl", "rb").read().split(b"\n")
lines[0] = with_deep(lines[0])
open(stem + ".jsonl", "wb").write(b"\n".join(lines))

def rebuilt(data, trailer_bytes, trailer):
    """The file with a deeper header: preamble and header, the middle unchanged, a new trailer."""
    length = struct.unpack_from("<I", data, 12)[0]
    header = with_deep(data[16:16 + length])
    body = data[:12] + struct.pack("<I", len(header)) + header + data[16 + length:len(data) - trailer_bytes]
    return body + trailer(data[len(data) - trailer_bytes:], zlib.crc32(body))

# Stream: the END! record (tag, length 12, image count, CRC-32 of everything before it).
data = open(valid + "/orb256.vprs", "rb").read()
open(stem + ".vprs", "wb").write(rebuilt(data, 24, lambda t, crc: t[:20] + struct.pack("<I", crc)))
# Index: the trailer (END, payload length, CRC-32 of everything before it).
data = open(work + "/good.vpri", "rb").read()
open(stem + ".vpri", "wb").write(rebuilt(data, 16, lambda t, crc: t[:12] + struct.pack("<I", crc)))
try:
    import h5py
    import numpy as np
except ImportError:
    sys.exit(0)
# A copy in the HDF5 1.8 format, whose attributes may exceed 64 KiB.
with h5py.File(valid + "/orb256.h5", "r") as f, h5py.File(stem + ".h5", "w", libver="v108") as g:
    for name in f:
        f.copy(f[name], g, name)
    for key, value in f.attrs.items():
        g.attrs[key] = value
    g.attrs["header"] = np.bytes_(with_deep(bytes(f.attrs["header"])))
PYEOF
}

# A ranking whose `#!` line (300 KB, under the 1 MiB line limit) nests 150,000 levels.
case_ranking() {
  printf 'images/0000.png\timages/0001.png\n' >"$WORK/gt.tsv"
  {
    printf '#! {"descriptor": "orb", "deep": '
    head -c "$DEPTH" /dev/zero | tr '\0' '['
    head -c "$DEPTH" /dev/zero | tr '\0' ']'
    printf '}\n# query\trank\treference\tscore\nimages/0000.png\t0\timages/0001.png\t3\n'
  } >"$WORK/deep.tsv"
  refused "deep.tsv: line 1: metadata: $DEEP 128 levels" vpr-evaluate -g "$WORK/gt.tsv" "$WORK/deep.tsv" -o "$WORK/out/m.json"
  refused "deep.tsv: line 1" vpr-merge "$WORK/deep.tsv" -o "$WORK/out/m.tsv"
  refused "deep.tsv: line 1" vpr-verify --queries "$SET" --database "$SET" "$WORK/deep.tsv" -o "$WORK/out/v.tsv"
  # The limit itself is read: 127 levels inside the metadata object.
  {
    printf '#! {"descriptor": "orb", "deep": '
    head -c 127 /dev/zero | tr '\0' '['
    head -c 127 /dev/zero | tr '\0' ']'
    printf '}\n# query\trank\treference\tscore\nimages/0000.png\t0\timages/0001.png\t3\n'
  } >"$WORK/limit.tsv"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/limit.tsv" -o "$WORK/m.json"
  expect_status 0
}

# The header of a descriptor set (text, stream, HDF5) and of an index file with a valid checksum.
case_headers() {
  deep_sets "$DEPTH" deep
  refused "deep.jsonl: line 1: $DEEP 129 levels" vpr-inspect "$WORK/deep.jsonl"
  refused "deep.jsonl: line 1" vpr-augment --cue kc:9x9 "$WORK/deep.jsonl" -o "$WORK/out/a.vprs"
  refused "deep.jsonl: line 1" vpr-index -m bf "$WORK/deep.jsonl" -o "$WORK/out/i.vpri"
  refused "deep.vprs: header: $DEEP 128 levels" vpr-inspect --check "$WORK/deep.vprs"
  refused "deep.vprs: header" vpr-query -i "$WORK/good.vpri" "$WORK/deep.vprs" -o "$WORK/out/r.tsv"
  refused "deep.vprs: header" vpr-augment --cue kc:9x9 "$WORK/deep.vprs" -o "$WORK/out/a.vprs"
  refused "deep.vpri: header: $DEEP 129 levels" vpr-inspect "$WORK/deep.vpri"
  refused "deep.vpri: header" vpr-query -i "$WORK/deep.vpri" "$SET" -o "$WORK/out/r.tsv"
  if [ -e "$WORK/deep.h5" ]; then
    # The forked HDF5 reader's child meets the header error as an ordinary error, not a crash.
    refused "deep.h5: attribute 'header': $DEEP 128 levels" vpr-inspect "$WORK/deep.h5"
    refused "deep.h5: attribute 'header'" vpr-index -m bf "$WORK/deep.h5" -o "$WORK/out/i.vpri"
  fi
  # From stdin, the same message names stdin.
  rm -rf "$WORK/out" && mkdir "$WORK/out"
  vpr-inspect - <"$WORK/deep.vprs" >/dev/null 2>"$WORK/stderr"
  status=$?
  err=$(cat "$WORK/stderr")
  expect_status 1
  expect_err_contains "stdin: header: $DEEP 128 levels"
}

# A header at the limit (128 levels) is read in every encoding, written in every encoding and indexed:
# a writer never writes what its reader refuses (the text preamble and the index header hold the
# header one level down).
case_headers_at_limit() {
  deep_sets 126 limit
  local f
  for f in limit.vprs limit.jsonl limit.vpri; do
    run vpr-inspect --check "$WORK/$f"
    expect_status 0
  done
  for f in x.vprs x.jsonl x.h5; do
    run vpr-inspect "$WORK/limit.vprs" -o "$WORK/$f"
    expect_status 0
    run vpr-index -q -m bf "$WORK/$f" -o "$WORK/$f.vpri"
    expect_status 0
    run vpr-query -q -i "$WORK/$f.vpri" "$WORK/$f" -o "$WORK/$f.tsv"
    expect_status 0
  done
  # One level more is refused.
  deep_sets 127 over
  for f in over.vprs over.jsonl; do
    run vpr-inspect --check "$WORK/$f"
    expect_status 1
    expect_err_contains "$DEEP"
  done
}

# Output that grows with the input, not faster: metadata of 40 KB nested 127 levels deep (within the
# limit) printed with dump(2) took 136 times its size in the metrics JSON (5.4 MB; 800 MB at 20,000
# levels before the limit), and a 100 KB label repeated on every PR-curve point 500 times its size.
case_output_growth() {
  printf 'images/0000.png\timages/0001.png\n' >"$WORK/gt.tsv"
  "$PY" - "$WORK/grow.tsv" <<'PYEOF' || fail "cannot write the ranking"
import sys
tower = "[" * 126 + "]" * 126
with open(sys.argv[1], "w") as f:
    f.write('#! {"descriptor": "orb", "label": "' + "L" * 100000 + '", "deep": [' + ",".join([tower] * 157) + "]}\n")
    f.write("# query\trank\treference\tscore\n")
    for i in range(500):
        f.write("images/0000.png\t%d\timages/%04d.png\t%d\n" % (i, i + 1, 1000 - i))
PYEOF
  local input
  input=$(stat -c %s "$WORK/grow.tsv")
  /usr/bin/time -f '%M' -o "$WORK/rss" vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/grow.tsv" -o "$WORK/m.json" \
    --pr-out "$WORK/pr.tsv" 2>"$WORK/stderr" || fail "vpr-evaluate failed: $(cat "$WORK/stderr")"
  local metrics curves rss
  metrics=$(stat -c %s "$WORK/m.json")
  curves=$(stat -c %s "$WORK/pr.tsv")
  rss=$(tail -n 1 "$WORK/rss")
  [ "$metrics" -lt $((2 * input)) ] || fail "metrics JSON of $metrics bytes from a ranking of $input"
  [ "$curves" -lt "$input" ] || fail "PR-curve TSV of $curves bytes from a ranking of $input"
  sanitized vpr-evaluate || [ "$rss" -lt 65536 ] || fail "$rss kB resident"
  # The provenance is all there, compact; the label is cut, and says so.
  "$PY" - "$WORK/m.json" "$WORK/grow.tsv" "$WORK/pr.tsv" <<'PYEOF' || fail "the metrics lost the provenance"
import json, sys
m = json.load(open(sys.argv[1]))["rankings"][0]
meta = json.loads(open(sys.argv[2]).readline()[2:])
assert m["provenance"] == meta
assert m["label"] == "L" * 200 + "... (100000 bytes)", m["label"][:300]
assert all(line.startswith(("# ranking", m["label"] + "\t")) for line in open(sys.argv[3]))
PYEOF
}

run_case "$@"
