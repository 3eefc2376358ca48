#!/usr/bin/env bash
# CLI tests of vpr-index and vpr-query (docs/vpr-index.md, docs/vpr-query.md) and of vpr-inspect on
# index files, on the real corridor images (tests/data/corridor).
. "$(dirname "$0")/lib.sh"
DATA="$VPR_SRC/tests/data"
PY=${VPR_PYTHON:-python3}
[ -n "$PY" ] || PY=python3

# ORB descriptor sets of the corridor references and queries (cached in $WORK for one case).
corridor_sets() {
  [ -s "$WORK/ref.vprs" ] && return
  (cd "$DATA/corridor" && vpr-extract -q --list ref.txt -o "$WORK/ref.vprs" && vpr-extract -q --list query.txt -o "$WORK/query.vprs") ||
    fail "extracting the corridor images failed"
}

data_lines() { grep -vc '^#' "$1"; }

case_help() {
  run vpr-index --help
  expect_status 0
  for opt in --method --output; do expect_out_contains "$opt"; done
  expect_out_contains "hbst:leaf=50,delta=0.1"
  run vpr-query --help
  expect_status 0
  for opt in --index --incremental --method --every --min-gap --threshold --threshold-ratio --score --top --label --output; do
    expect_out_contains "$opt"
  done
}

case_bad_usage() {
  corridor_sets
  run vpr-index "$WORK/ref.vprs" -o "$WORK/x.vpri"
  expect_status 2
  expect_err_contains "--method"
  run vpr-index -m nope "$WORK/ref.vprs" -o "$WORK/x.vpri"
  expect_status 2
  expect_err_contains "unknown search method 'nope' (known: bf, hbst"
  run vpr-index -m hbst:leaf=0 "$WORK/ref.vprs" -o "$WORK/x.vpri"
  expect_status 2
  expect_err_contains "hbst: leaf=0: must be in [1, 1000000000]"
  run vpr-index -m hbst:depth=3 "$WORK/ref.vprs" -o "$WORK/x.vpri"
  expect_status 2
  expect_err_contains "unknown parameter 'depth'"
  [ ! -e "$WORK/x.vpri" ] || fail "a refused run left an index"
  run vpr-query "$WORK/query.vprs"
  expect_status 2
  expect_err_contains "give --index FILE, or --incremental --method SPEC"
  run vpr-query --incremental "$WORK/ref.vprs"
  expect_status 2
  expect_err_contains "--incremental needs --method"
  run vpr-index -m bf "$WORK/ref.vprs" -o "$WORK/db.vpri"
  expect_status 0
  run vpr-query -i "$WORK/db.vpri" --score votes "$WORK/query.vprs"
  expect_status 2
  expect_err_contains "--score votes: method bf offers mutual, nearest"
  run vpr-query -i "$WORK/db.vpri" --min-gap 5 "$WORK/query.vprs"
  expect_status 2
  run vpr-query -i "$WORK/db.vpri" --threshold-ratio 2 "$WORK/query.vprs"
  expect_status 2
  expect_no_stdout
}

# Index, query and evaluate the real corridor images with both methods.
case_corridor_end_to_end() {
  corridor_sets
  run vpr-groundtruth pairs "$DATA/corridor/gt.txt" -o "$WORK/gt.tsv"
  expect_status 0
  local m
  for m in bf hbst; do
    run vpr-index -m "$m" "$WORK/ref.vprs" -o "$WORK/db.vpri"
    expect_status 0
    expect_err_contains "111 images"
    run vpr-query -i "$WORK/db.vpri" "$WORK/query.vprs" --threshold 40 -o "$WORK/r.tsv"
    expect_status 0
    head -2 "$WORK/r.tsv" | tail -1 | grep -qx $'# query\trank\treference\tscore\tmatches\tseconds' || fail "$m: no column header"
    # Every query appears, contiguously, ranks from 0, scores non-increasing, matches / score consistent.
    "$PY" - "$WORK/r.tsv" "$m" <<'PYEOF' || fail "$m: malformed ranking"
import json, sys
lines = open(sys.argv[1]).read().splitlines()
meta = json.loads(lines[0][2:])
assert meta["method"].startswith(sys.argv[2].split(":")[0]), meta["method"]
assert meta["threshold"] == 40 and meta["descriptor"] == "orb" and meta["protocol"] == "index"
assert "build_seconds" in meta and meta["history"][0]["program"] == "vpr-extract"
by = {}
order = []
for l in lines[2:]:
    q, rank, ref, score, matches, sec = l.split("\t")
    if q not in by: by[q] = []; order.append(q)
    assert order[-1] == q, "lines of a query are not contiguous"
    by[q].append((int(rank), ref, float(score) if score else None, int(matches) if matches else 0, float(sec)))
assert len(by) == 111, len(by)
for q, items in by.items():
    assert [r for r, *_ in items] == list(range(len(items)))
    scores = [s for _, _, s, _, _ in items if s is not None]
    assert scores == sorted(scores, reverse=True)
    assert len({sec for *_, sec in items}) == 1
PYEOF
    run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/m.json"
    expect_status 0
    "$PY" - "$WORK/m.json" "$m" <<'PYEOF' || fail "$m: mAP too low"
import json, sys
m = json.load(open(sys.argv[1]))["rankings"][0]
print(sys.argv[2], "corridor mAP", m["map"], "R@1", m["recall_at"]["1"], file=sys.stderr)
# A random ranking has an mAP near 0.05 here; measured: bf 0.32, hbst (approximate) 0.12.
assert m["map"] > {"bf": 0.25, "hbst": 0.09}[sys.argv[2]], m["map"]
PYEOF
  done
  # --top 1: at most one line per query.
  run vpr-query -i "$WORK/db.vpri" "$WORK/query.vprs" --top 1 -o "$WORK/top.tsv"
  expect_status 0
  [ "$(data_lines "$WORK/top.tsv")" -eq 111 ] || fail "--top 1 wrote $(data_lines "$WORK/top.tsv") lines"
}

case_pipes_and_files_agree() {
  corridor_sets
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "index"
  vpr-query -q -i "$WORK/db.vpri" "$WORK/query.vprs" -o "$WORK/file.tsv" || fail "query file"
  vpr-inspect "$WORK/query.vprs" -o - -f | vpr-query -q -i "$WORK/db.vpri" - >"$WORK/pipe.tsv" || fail "query pipe"
  vpr-index -q -m bf "$WORK/ref.vprs" -f | vpr-query -q -i - "$WORK/query.vprs" >"$WORK/idxpipe.tsv" || fail "index through a pipe"
  cut -f1-5 "$WORK/file.tsv" | grep -v '^#' >"$WORK/a"
  cut -f1-5 "$WORK/pipe.tsv" | grep -v '^#' >"$WORK/b"
  cut -f1-5 "$WORK/idxpipe.tsv" | grep -v '^#' >"$WORK/c"
  cmp -s "$WORK/a" "$WORK/b" || fail "ranking from a pipe differs from the ranking from a file"
  cmp -s "$WORK/a" "$WORK/c" || fail "ranking from an index on stdin differs"
  # Threads change nothing but the time.
  vpr-query -q -t 2 -i "$WORK/db.vpri" "$WORK/query.vprs" | cut -f1-5 | grep -v '^#' >"$WORK/d"
  cmp -s "$WORK/a" "$WORK/d" || fail "-t 2 changed the ranking"
}

# The first query's lines arrive while the queries are still being produced.
case_streams_per_query() {
  corridor_sets
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "index"
  # Split the stream encoding after the second record (formats/descriptor-set.md sec. 4).
  "$PY" - "$WORK/query.vprs" "$WORK/head" "$WORK/tail" <<'PYEOF' || fail "splitting the stream"
import struct, sys
b = open(sys.argv[1], "rb").read()
L = struct.unpack_from("<I", b, 12)[0]
at = 16 + L
for _ in range(2):
    at += 12 + struct.unpack_from("<Q", b, at + 4)[0]
open(sys.argv[2], "wb").write(b[:at]); open(sys.argv[3], "wb").write(b[at:])
PYEOF
  mkfifo "$WORK/fifo"
  vpr-query -q -i "$WORK/db.vpri" "$WORK/fifo" >"$WORK/out.tsv" 2>"$WORK/err" &
  local pid=$! i
  exec 3>"$WORK/fifo"
  cat "$WORK/head" >&3
  for i in $(seq 50); do
    grep -q '^query/0000001.jpg' "$WORK/out.tsv" 2>/dev/null && break
    sleep 0.1
  done
  grep -q '^query/0000001.jpg' "$WORK/out.tsv" || { exec 3>&-; kill $pid; fail "no line of the second query before the input ended"; }
  cat "$WORK/tail" >&3
  exec 3>&-
  wait $pid || fail "vpr-query failed: $(cat "$WORK/err")"
  [ "$(cut -f1 "$WORK/out.tsv" | grep -v '^#' | sort -u | wc -l)" -eq 111 ] || fail "not every query was ranked"
}

case_layout_mismatch() {
  corridor_sets
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "index"
  vpr-augment -q --cue kc:9x9 --weight 2 "$WORK/query.vprs" -o "$WORK/query.kc.vprs" || fail "augment"
  run vpr-query -i "$WORK/db.vpri" "$WORK/query.kc.vprs"
  expect_status 1
  expect_err_contains "query.kc.vprs: descriptor layout orb 256 bits + kc:9x9,weight=2"
  expect_err_contains "differs from the index's orb 256 bits = 256 stored bits"
  run vpr-index -m bf "$WORK/ref.vprs" "$WORK/query.kc.vprs" -o "$WORK/both.vpri"
  expect_status 1
  expect_err_contains "differs from the index's"
  [ ! -e "$WORK/both.vpri" ] || fail "a failed vpr-index left its output"
  run vpr-index -m bf "$WORK/ref.vprs" "$WORK/ref.vprs" -o "$WORK/both.vpri"
  expect_status 1
  # The shared unique-name check (core/name.hpp), naming the file and both records.
  expect_err_contains "$WORK/ref.vprs: record 0: image name 'ref/0000000.jpg' was already used ($WORK/ref.vprs: record 0)"
}

case_corrupt_index() {
  corridor_sets
  local m size
  for m in bf hbst; do
    vpr-index -q -m $m "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "index"
    size=$(stat -c %s "$WORK/db.vpri")
    head -c $((size / 2)) "$WORK/db.vpri" >"$WORK/cut.vpri"
    run vpr-query -i "$WORK/cut.vpri" "$WORK/query.vprs"
    expect_status 1
    expect_err_contains "truncated"
    expect_no_stdout
    cp "$WORK/db.vpri" "$WORK/flip.vpri"
    printf '\xff' | dd of="$WORK/flip.vpri" bs=1 seek=$((size - 40)) conv=notrunc status=none
    run vpr-query -i "$WORK/flip.vpri" "$WORK/query.vprs"
    expect_status 1
    expect_err_contains "corrupt"
    run vpr-inspect --check "$WORK/flip.vpri"
    expect_status 1
  done
}

case_inspect_index() {
  corridor_sets
  vpr-index -q -m hbst:leaf=20 "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "index"
  run vpr-inspect "$WORK/db.vpri"
  expect_status 0
  "$PY" -c 'import json,sys; j=json.load(open(sys.argv[1])); assert j["method"]=="hbst" and j["params"]["leaf"]==20 and j["images"]==111, j' "$WORK/stdout" ||
    fail "header JSON of the index"
  run vpr-inspect --summary "$WORK/db.vpri"
  expect_status 0
  for key in "method:              hbst:delta=0.1,leaf=20" "images:              111" "bytes" depth leaves leaf_size; do
    expect_out_contains "$key"
  done
  run vpr-inspect --summary --json "$WORK/db.vpri"
  expect_status 0
  "$PY" -c 'import json,sys; j=json.load(open(sys.argv[1])); assert j["stats"]["depth"]>=1 and j["bytes_per_descriptor"]>32, j' "$WORK/stdout" ||
    fail "summary JSON of the index"
  run vpr-inspect --check "$WORK/db.vpri"
  expect_status 0
  expect_out_contains "ok: index hbst:delta=0.1,leaf=20, 111 images"
  run vpr-inspect --dump "$WORK/db.vpri"
  expect_status 2
  expect_err_contains "is an index file"
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/bf.vpri" || fail "index"
  run vpr-inspect --summary "$WORK/bf.vpri"
  expect_status 0
  expect_out_contains "32.0 per descriptor"
}

# The paper's KITTI protocol on the corridor reference sequence: every 2nd frame, min gap 10.
case_incremental() {
  corridor_sets
  local m
  for m in bf hbst; do
    run vpr-query --incremental -m $m --every 2 --min-gap 10 --threshold 40 "$WORK/ref.vprs" -o "$WORK/inc.tsv"
    expect_status 0
    "$PY" - "$WORK/inc.tsv" <<'PYEOF' || fail "$m: incremental ranking breaks the protocol"
import json, sys
lines = open(sys.argv[1]).read().splitlines()
meta = json.loads(lines[0][2:])
assert meta["protocol"] == "incremental" and meta["every"] == 2 and meta["min_gap"] == 10
queries, pairs = [], 0
for l in lines[2:]:
    q, rank, ref, score, matches, sec = l.split("\t")
    qi = int(q.split("/")[1][:7])
    if not queries or queries[-1] != qi: queries.append(qi)
    if ref == "-": continue
    ri = int(ref.split("/")[1][:7])
    assert ri % 2 == 0 and qi - ri >= 10, (q, ref)
    pairs += 1
assert queries == list(range(0, 111, 2)), queries
assert pairs > 0
PYEOF
  done
}

# mih is exact: its rankings (query, rank, reference, score, matches) are bf's, from an index file
# (both scores, -t 2) and in the incremental protocol; its index shows the substrings in vpr-inspect.
case_mih_equals_bf() {
  corridor_sets
  local m
  for m in bf mih; do
    vpr-index -q -m $m "$WORK/ref.vprs" -o "$WORK/$m.vpri" || fail "vpr-index -m $m failed"
    vpr-query -q -t 2 -i "$WORK/$m.vpri" --threshold 40 -o "$WORK/$m.tsv" "$WORK/query.vprs" || fail "vpr-query $m failed"
    vpr-query -q -i "$WORK/$m.vpri" --threshold 50 --score nearest -o "$WORK/$m.near.tsv" "$WORK/query.vprs" ||
      fail "vpr-query --score nearest $m failed"
    vpr-query -q -t 2 --incremental -m $m --every 2 --min-gap 10 --threshold 40 "$WORK/ref.vprs" -o "$WORK/$m.inc.tsv" ||
      fail "vpr-query --incremental -m $m failed"
  done
  local f
  for f in tsv near.tsv inc.tsv; do
    [ "$(grep -v '^#' "$WORK/bf.$f" | grep -vc $'\t-\t')" -gt 50 ] || fail "bf.$f: too few matches"
    cmp -s <(grep -v '^#' "$WORK/bf.$f" | cut -f1-5) <(grep -v '^#' "$WORK/mih.$f" | cut -f1-5) ||
      fail "mih ranks differently from bf ($f)"
  done
  run vpr-inspect --summary "$WORK/mih.vpri"
  expect_status 0
  for key in "method:              mih:substrings=auto" "substrings:          1" widths radii buckets largest_bucket; do
    expect_out_contains "$key"
  done
}

# --seed feeds a method's seed parameter that the spec leaves at 0; a seed in the spec wins.
case_seed_option() {
  corridor_sets
  vpr-index -q -m lsh --seed 7 "$WORK/ref.vprs" -o "$WORK/a.vpri" || fail "index with --seed"
  vpr-index -q -m lsh:seed=3 --seed 7 "$WORK/ref.vprs" -o "$WORK/b.vpri" || fail "index with seed=3"
  "$PY" - "$WORK/a.vpri" "$WORK/b.vpri" <<'PYEOF' || fail "seed parameters"
import json, struct, sys
def params(path):
    b = open(path, "rb").read()
    n = struct.unpack_from("<I", b, 12)[0]
    return json.loads(b[16:16 + n])["params"]
assert params(sys.argv[1])["seed"] == 7, params(sys.argv[1])
assert params(sys.argv[2])["seed"] == 3, params(sys.argv[2])
PYEOF
}

# -t N runs N queries at a time: every method ranks as with one thread, from a file and from a pipe,
# and the queries come out in input order.
case_threads_agree() {
  corridor_sets
  local m
  for m in bf hbst lsh bow:k=4,levels=3; do
    vpr-index -q -m "$m" "$WORK/ref.vprs" -o "$WORK/i.vpri" || fail "vpr-index -m $m failed"
    vpr-query -q -t 1 -i "$WORK/i.vpri" -o "$WORK/t1.tsv" "$WORK/query.vprs" || fail "vpr-query -t 1 failed ($m)"
    vpr-query -q -t 3 -i "$WORK/i.vpri" -o "$WORK/t3.tsv" "$WORK/query.vprs" || fail "vpr-query -t 3 failed ($m)"
    cat "$WORK/query.vprs" | vpr-query -q -t 3 -i "$WORK/i.vpri" -o "$WORK/t3p.tsv" - || fail "vpr-query -t 3 from a pipe failed ($m)"
    cmp -s <(grep -v '^#' "$WORK/t1.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/t3.tsv" | cut -f1-5) ||
      fail "$m: -t 3 ranks differently from -t 1"
    cmp -s <(grep -v '^#' "$WORK/t1.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/t3p.tsv" | cut -f1-5) ||
      fail "$m: -t 3 from a pipe ranks differently from -t 1"
  done
  # Queries in input order: the first field changes exactly 110 times (111 queries, each one block).
  [ "$(grep -v '^#' "$WORK/t3.tsv" | cut -f1 | uniq | wc -l)" -eq 111 ] || fail "queries are not in blocks in input order"
  cmp -s <(grep -v "^#" "$WORK/t3.tsv" | cut -f1 | uniq) <(grep -v "^#" "$DATA/corridor/query.txt") || fail "queries not in input order"
}

# --train-vocabulary over two sets: the vocabulary file (binary or ORB-SLAM text) serves as
# vocabulary= of an index, which ranks and scores as one trained on the same descriptors in place; a set of
# another layout and a method that is not bow are refused.
case_train_vocabulary() {
  corridor_sets
  run vpr-index -m bow:k=4,levels=3 --train-vocabulary "$WORK/ref.vprs" "$WORK/query.vprs" -o "$WORK/voc.vprv"
  expect_status 0
  expect_err_contains "vocabulary of 64 words (85 nodes, k=4, L=3) from 222 images"
  run vpr-index -m bow:k=4,levels=3 --train-vocabulary "$WORK/ref.vprs" "$WORK/query.vprs" -o "$WORK/voc.txt"
  expect_status 0
  [ "$(head -c 6 "$WORK/voc.txt")" = "4 3 0 " ] || fail "the .txt vocabulary is not ORB-SLAM's text format: $(head -c 40 "$WORK/voc.txt")"
  local v
  for v in voc.vprv voc.txt; do
    run vpr-index -m "bow:k=4,levels=3,vocabulary=$WORK/$v" "$WORK/ref.vprs" -o "$WORK/$v.vpri"
    expect_status 0
    run vpr-query -i "$WORK/$v.vpri" -o "$WORK/$v.tsv" "$WORK/query.vprs"
    expect_status 0
  done
  cmp -s <(grep -v '^#' "$WORK/voc.vprv.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/voc.txt.tsv" | cut -f1-5) ||
    fail "the binary and the text vocabulary rank differently"
  [ "$(data_lines "$WORK/voc.vprv.tsv")" -gt 111 ] || fail "the vocabulary index ranked nothing"
  # One meaning per score: trained on ref alone, saved and loaded, it scores as trained in place,
  # min_train's scaling (ref's descriptors / 10^7) included.
  run vpr-index -q -m bow:k=4,levels=3 --train-vocabulary "$WORK/ref.vprs" -o "$WORK/ref.vprv"
  expect_status 0
  local spec
  for spec in "bow:k=4,levels=3,min_train=10000000" "bow:k=4,levels=3,min_train=10000000,vocabulary=$WORK/ref.vprv"; do
    run vpr-index -q -m "$spec" "$WORK/ref.vprs" -o "$WORK/scaled.vpri"
    expect_status 0
    vpr-query -q -i "$WORK/scaled.vpri" "$WORK/query.vprs" | grep -v '^#' | cut -f1-5 >>"$WORK/scaled.tsv" ||
      fail "query failed"
  done
  local half
  half=$(($(wc -l <"$WORK/scaled.tsv") / 2))
  [ "$half" -gt 111 ] || fail "the scaled indexes ranked nothing"
  cmp -s <(head -n "$half" "$WORK/scaled.tsv") <(tail -n "$half" "$WORK/scaled.tsv") ||
    fail "a vocabulary from its file scores unlike the same vocabulary trained in place"
  vpr-augment -q --cue kc:9x9,weight=2 "$WORK/query.vprs" -o "$WORK/query.kc.vprs" || fail "augment failed"
  run vpr-index -m bow:k=4,levels=3 --train-vocabulary "$WORK/ref.vprs" "$WORK/query.kc.vprs" -o "$WORK/bad.vprv"
  expect_status 1
  expect_err_contains "query.kc.vprs: descriptor layout orb 256 bits + kc:9x9,weight=2"
  [ ! -e "$WORK/bad.vprv" ] || fail "a failed training left its output"
  run vpr-index -m bf --train-vocabulary "$WORK/ref.vprs" -o "$WORK/bad.vprv"
  expect_status 2
  expect_err_contains "--train-vocabulary needs -m bow"
}

run_case "$@"
