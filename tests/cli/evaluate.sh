#!/usr/bin/env bash
# CLI tests of vpr-groundtruth and vpr-evaluate (docs/vpr-groundtruth.md, docs/vpr-evaluate.md).
. "$(dirname "$0")/lib.sh"
DATA="$VPR_SRC/tests/data"
PY=${VPR_PYTHON:-python3}
[ -n "$PY" ] || PY=python3

# A hand-made ranking of the first three corridor queries: query/0000000 finds its positives at
# ranks 0 and 2 (AP by hand below), query/0000001 finds none in its top 2, query/0000002 is perfect.
corridor_ranking() {
  {
    printf '#! {"descriptor": "orb", "method": "bf", "lambda": %s, "label": "%s"}\n' "${2:-0}" "${3:-orb-bf}"
    printf '# query\trank\treference\tscore\tmatches\tseconds\n'
    printf 'query/0000000.jpg\t0\tref/0000000.jpg\t90\t90\t0.25\n'
    printf 'query/0000000.jpg\t1\tref/0000050.jpg\t80\t80\t0.25\n'
    printf 'query/0000000.jpg\t2\tref/0000001.jpg\t70\t70\t0.25\n'
    printf 'query/0000001.jpg\t0\tref/0000060.jpg\t60\t60\t0.75\n'
    printf 'query/0000001.jpg\t1\tref/0000070.jpg\t50\t50\t0.75\n'
    printf 'query/0000002.jpg\t0\tref/0000002.jpg\t95\t95\t0.5\n'
  } >"$1"
}

corridor_gt() {
  run vpr-groundtruth pairs "$DATA/corridor/gt.txt" -o "$WORK/gt.tsv" --queries-out "$WORK/q.txt" --list-out "$WORK/all.txt"
  expect_status 0
  expect_no_stdout
}

# run_stdin FILE CMD...: as run, with FILE on stdin.
run_stdin() {
  local input=$1
  shift
  "$@" <"$input" >"$WORK/stdout" 2>"$WORK/stderr"
  status=$?
  out=$(cat "$WORK/stdout")
  err=$(cat "$WORK/stderr")
}

# png_check FILE WIDTH HEIGHT RRGGBB...: FILE is a PNG (signature, chunk CRCs, IHDR, IDAT inflated
# and unfiltered here, independently of OpenCV) of that size, not blank, holding pixels of exactly
# each colour given.
png_check() {
  "$PY" - "$@" <<'PYEOF' || fail "$1 is not the expected PNG"
import struct, sys, zlib
path, want_w, want_h, wanted = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
data = open(path, "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "no PNG signature"
pos, chunks = 8, []
while pos < len(data):
    n, kind = struct.unpack(">I4s", data[pos:pos + 8])
    body = data[pos + 8:pos + 8 + n]
    assert struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0] == zlib.crc32(kind + body), "bad CRC"
    chunks.append((kind, body))
    pos += 12 + n
assert chunks[0][0] == b"IHDR" and chunks[-1][0] == b"IEND", [c[0] for c in chunks]
w, h, depth, ctype = struct.unpack(">IIBB", chunks[0][1][:10])
assert (w, h) == (want_w, want_h), (w, h)
assert depth == 8 and ctype in (2, 6), (depth, ctype)
bpp = 3 if ctype == 2 else 4
raw = zlib.decompress(b"".join(b for k, b in chunks if k == b"IDAT"))
stride = w * bpp
assert len(raw) == h * (stride + 1)
prev, colours = bytearray(stride), {}
for y in range(h):
    f, row = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
    for i in range(stride):
        a = row[i - bpp] if i >= bpp else 0
        b = prev[i]
        c = prev[i - bpp] if i >= bpp else 0
        if f == 1: row[i] = (row[i] + a) & 255
        elif f == 2: row[i] = (row[i] + b) & 255
        elif f == 3: row[i] = (row[i] + (a + b) // 2) & 255
        elif f == 4:
            p = a + b - c
            pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
            row[i] = (row[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
    for x in range(0, stride, bpp):
        k = bytes(row[x:x + 3])
        colours[k] = colours.get(k, 0) + 1
    prev = row
ink = sum(n for k, n in colours.items() if k != b"\xff\xff\xff")
assert 0.01 * w * h < ink < 0.5 * w * h, ("blank or full", ink)
assert colours.get(b"\x00\x00\x00", 0) > 500, "no black frame or text"
for hexc in wanted:
    assert colours.get(bytes.fromhex(hexc), 0) > 100, ("colour missing", hexc)
PYEOF
}

case_help() {
  run vpr-evaluate --help
  expect_status 0
  for opt in --ground-truth --at --ap-rule --output --format --pr-out --plot --plot-sweep --title; do expect_out_contains "$opt"; done
  run vpr-groundtruth --help
  expect_status 0
  for opt in --prefix --suffix --every --min-gap --max-distance --max-angle --frame-pattern --list-out --queries-out; do
    expect_out_contains "$opt"
  done
}

case_bad_option() {
  run vpr-evaluate --bogus -g x r.tsv
  expect_status 2
  expect_no_stdout
  expect_err_contains "vpr-evaluate: error:"
  run vpr-groundtruth nosuchform x
  expect_status 2
  expect_no_stdout
  run vpr-evaluate -g "$WORK/gt.tsv" --ap-rule median r.tsv
  expect_status 2
  expect_no_stdout
}

case_missing_file() {
  corridor_gt
  run vpr-evaluate -g "$WORK/gt.tsv" "$WORK/nope.tsv"
  expect_status 1
  expect_no_stdout
  expect_err_contains "$WORK/nope.tsv: cannot open"
  run vpr-evaluate -g "$WORK/nogt.tsv" "$WORK/nope.tsv"
  expect_status 1
  expect_err_contains "$WORK/nogt.tsv: cannot open"
  run vpr-groundtruth pairs "$WORK/none.txt" -o "$WORK/x.tsv"
  expect_status 1
  expect_err_contains "$WORK/none.txt"
  [ ! -e "$WORK/x.tsv" ] || fail "a failed run left its output"
}

case_pipeline_corridor() {
  corridor_gt
  [ "$(wc -l <"$WORK/q.txt")" -eq 111 ] || fail "expected 111 corridor queries, got $(wc -l <"$WORK/q.txt")"
  # positives: every relevant ref on the gt.txt lines (counted independently with awk)
  local want got
  want=$(awk '!/^#/ && NF { n += NF - 1 } END { print n }' "$DATA/corridor/gt.txt")
  got=$(grep -vc '^#' "$WORK/gt.tsv")
  [ "$want" = "$got" ] || fail "gt.tsv has $got pairs, gt.txt $want"
  corridor_ranking "$WORK/r.tsv"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/m.json" --pr-out "$WORK/pr.tsv"
  expect_status 0
  "$PY" - "$WORK/m.json" <<'PYEOF' || fail "metrics differ from the hand-computed values"
import json, sys
m = json.load(open(sys.argv[1]))["rankings"][0]
# AP by hand: query 0 hits at ranks 0 and 2 of its P positives: (1/P)*1 + (1/P)*(1/2+2/3)/2;
# query 1 finds none (0); query 2 hits at rank 0 (1/P); the other 108 queries are not ranked (0).
pos = {}
for line in open(sys.argv[1].replace("m.json", "gt.tsv")):
    if not line.startswith("#"):
        q = line.split("\t")[0]; pos[q] = pos.get(q, 0) + 1
ap0 = (1/pos["query/0000000.jpg"]) * 1 + (1/pos["query/0000000.jpg"]) * (0.5 + 2/3) / 2
ap2 = (1/pos["query/0000002.jpg"]) * 1
n = len(pos)
assert abs(m["per_query"]["query/0000000.jpg"] - ap0) < 1e-9, m["per_query"]["query/0000000.jpg"]
assert m["per_query"]["query/0000001.jpg"] == 0
assert abs(m["map"] - (ap0 + ap2) / n) < 1e-9, m["map"]
assert abs(m["recall_at"]["1"] - 2 / n) < 1e-9
assert m["queries"]["ground_truth"] == 111 and len(m["queries"]["not_ranked"]) == 108
assert abs(m["mean_seconds_per_image"] - 0.5) < 1e-9
assert m["provenance"]["descriptor"] == "orb" and m["provenance"]["method"] == "bf"
for k in ["map", "recall_at", "precision_at", "max_f1", "pr_auc", "recall_at_100_precision", "queries", "per_query"]:
    assert k in m, k
# by score: 95 (+), 90 (+), 80 (-): precision 1 holds for the top 2 pairs
assert abs(m["recall_at_100_precision"] - 2 / sum(pos.values())) < 1e-9, m["recall_at_100_precision"]
PYEOF
  grep -q $'^orb-bf\tschedule\t' "$WORK/pr.tsv" || fail "no schedule curve in pr.tsv"
  grep -q $'^orb-bf\tscore\t' "$WORK/pr.tsv" || fail "no score curve in pr.tsv"
  run vpr-evaluate -g "$WORK/gt.tsv" "$WORK/r.tsv" --format table
  expect_status 0
  expect_out_contains "orb-bf"
  expect_out_contains "mAP"
}

# A run that fails leaves none of its outputs: the plot's folder does not exist, so no
# metrics, no PR TSV, and nothing on stdout; a sweep over a parameter the rankings lack, likewise.
# Files of an earlier run are left as they were.
case_no_leftovers() {
  corridor_gt
  corridor_ranking "$WORK/r.tsv" 4
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/m.json" --pr-out "$WORK/pr.tsv" --plot "$WORK/no/such/x.svg"
  expect_status 1
  expect_err_contains "$WORK/no/such/x.svg"
  [ ! -e "$WORK/m.json" ] || fail "the failed run left m.json behind"
  [ ! -e "$WORK/pr.tsv" ] || fail "the failed run left pr.tsv behind"
  [ -z "$(ls -A "$WORK" | grep '\.tmp$')" ] || fail "temporary files left: $(ls -A "$WORK")"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" --plot "$WORK/no/such/x.svg"
  expect_status 1
  expect_no_stdout
  printf 'old\n' >"$WORK/m.json"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/m.json" --plot "$WORK/pr.svg" \
    --plot-sweep weight --plot-sweep-out "$WORK/sweep.svg"
  expect_status 2
  expect_err_contains "no number 'weight'"
  [ "$(cat "$WORK/m.json")" = old ] || fail "the failed run replaced m.json"
  [ ! -e "$WORK/pr.svg" ] || fail "the failed run left pr.svg behind"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/m.json" --plot "$WORK/pr.svg" \
    --plot-sweep lambda --plot-sweep-out "$WORK/sweep.svg"
  expect_status 0
  [ -s "$WORK/m.json" ] && [ -s "$WORK/pr.svg" ] && [ -s "$WORK/sweep.svg" ] || fail "a successful run lacks an output"
}

# vpr-groundtruth writes -o, --queries-out and --list-out together or not at all.
case_groundtruth_no_leftovers() {
  run vpr-groundtruth pairs "$DATA/corridor/gt.txt" -o "$WORK/gt.tsv" --queries-out "$WORK/q.txt" --list-out "$WORK/no/all.txt"
  expect_status 1
  expect_err_contains "$WORK/no/all.txt"
  [ ! -e "$WORK/gt.tsv" ] && [ ! -e "$WORK/q.txt" ] || fail "the failed run left outputs: $(ls "$WORK")"
  run vpr-groundtruth pairs "$DATA/corridor/gt.txt" --queries-out "$WORK/no/q.txt"
  expect_status 1
  expect_no_stdout
  run vpr-groundtruth pairs "$DATA/corridor/gt.txt" -o "$WORK/gt.tsv" --queries-out "$WORK/q.txt" --list-out "$WORK/all.txt"
  expect_status 0
  [ -s "$WORK/gt.tsv" ] && [ -s "$WORK/q.txt" ] && [ -s "$WORK/all.txt" ] || fail "a successful run lacks an output"
}

case_svg_parses() {
  corridor_gt
  corridor_ranking "$WORK/a.tsv" 0 "orb-l0"
  corridor_ranking "$WORK/b.tsv" 4 "orb-l4"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/a.tsv" "$WORK/b.tsv" -o "$WORK/m.json" --plot "$WORK/pr.svg" \
    --plot-sweep lambda:map --plot-sweep-out "$WORK/sweep.svg" --title "corridor, BF"
  expect_status 0
  for f in pr.svg sweep.svg; do
    "$PY" -c 'import sys, xml.dom.minidom as m; d = m.parse(sys.argv[1]); assert d.documentElement.tagName == "svg"; t = "".join(n.firstChild.data for n in d.getElementsByTagName("text") if n.firstChild); assert "corridor, BF" in t, t' \
      "$WORK/$f" || fail "$f is not a readable SVG"
  done
  grep -q "orb-l4" "$WORK/pr.svg" || fail "legend lacks the second ranking"
  grep -q ">recall<" "$WORK/pr.svg" || fail "the x axis is not labelled"
}

case_malformed_ranking() {
  corridor_gt
  corridor_ranking "$WORK/r.tsv"
  printf 'query/0000003.jpg\tfour\tref/0000003.jpg\t1\t1\t0.1\n' >>"$WORK/r.tsv"
  run vpr-evaluate -g "$WORK/gt.tsv" "$WORK/r.tsv"
  expect_status 1
  expect_no_stdout
  expect_err_contains "$WORK/r.tsv: line 9: rank 'four'"
  printf 'q\tr\tperhaps\n' >"$WORK/bad.tsv"
  run vpr-evaluate -g "$WORK/bad.tsv" "$WORK/r.tsv"
  expect_status 1
  expect_err_contains "$WORK/bad.tsv: line 1:"
}

case_unknown_names() {
  corridor_gt
  corridor_ranking "$WORK/r.tsv"
  printf 'query/9999.jpg\t0\tref/0000003.jpg\t1\t1\t0.1\n' >>"$WORK/r.tsv"
  run vpr-evaluate -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/m.json"
  expect_status 0
  expect_err_contains "1 queries are not in the ground truth"
  "$PY" -c 'import json,sys; q = json.load(open(sys.argv[1]))["rankings"][0]["queries"]; assert q["unknown"] == 1 and q["unknown_names"] == ["query/9999.jpg"], q' "$WORK/m.json" ||
    fail "unknown query not reported in the JSON"
}

case_kitti_groundtruth() {
  run vpr-groundtruth kitti-poses "$DATA/groundtruth/kitti00/00.txt" -o "$WORK/k.tsv" --queries-out "$WORK/kq.txt"
  expect_status 0
  [ "$(wc -l <"$WORK/kq.txt")" -eq 455 ] || fail "expected 455 processed frames"
  [ "$(grep -vc '^#' "$WORK/k.tsv")" -gt 455 ] || fail "KITTI 00 gave no loop closures"
  run vpr-groundtruth oxford "$DATA/groundtruth/oxford5k_gt" -o "$WORK/o.tsv" --queries-out "$WORK/oq.txt"
  expect_status 0
  [ "$(wc -l <"$WORK/oq.txt")" -eq 55 ] || fail "expected 55 Oxford queries"
  grep -q $'^all_souls_000013.jpg\tall_souls_000220.jpg\tjunk$' "$WORK/o.tsv" || fail "junk label missing"
}

case_png_parses() {
  corridor_gt
  corridor_ranking "$WORK/a.tsv" 0 "orb-l0"
  corridor_ranking "$WORK/b.tsv" 4 "orb-l4"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/a.tsv" "$WORK/b.tsv" -o "$WORK/m.json" --plot "$WORK/pr.png" \
    --plot-sweep lambda:map --plot-sweep-out "$WORK/sweep.PNG" --title "corridor, BF"
  expect_status 0
  expect_no_stdout
  # PR: two series (blue, red); sweep: one line per descriptor (one descriptor, blue)
  png_check "$WORK/pr.png" 1440 1080 1f77b4 d62728
  png_check "$WORK/sweep.PNG" 1440 1080 1f77b4
  # the same figure as SVG, chosen by the extension, in the same run
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/a.tsv" "$WORK/b.tsv" -o "$WORK/m.json" --plot "$WORK/pr.svg" \
    --plot-sweep lambda:map --plot-sweep-out "$WORK/sweep.png"
  expect_status 0
  head -c 5 "$WORK/pr.svg" | grep -q '<?xml' || fail "pr.svg is not SVG"
  png_check "$WORK/sweep.png" 1440 1080 1f77b4
  # any other extension is a usage error, and nothing is written
  for bad in "--plot $WORK/pr.pdf" "--plot $WORK/pr" "--plot-sweep lambda --plot-sweep-out $WORK/s.jpg"; do
    # shellcheck disable=SC2086
    run vpr-evaluate -g "$WORK/gt.tsv" "$WORK/a.tsv" -o "$WORK/m2.json" $bad
    expect_status 2
    expect_no_stdout
    expect_err_contains "must end in .svg or .png"
  done
  [ ! -e "$WORK/m2.json" ] && [ ! -e "$WORK/pr.pdf" ] && [ ! -e "$WORK/s.jpg" ] || fail "a usage error wrote files"
}

case_stdin_inputs() {
  corridor_gt
  corridor_ranking "$WORK/r.tsv"
  run vpr-evaluate -q -g "$WORK/gt.tsv" "$WORK/r.tsv" -o "$WORK/files.json"
  expect_status 0
  # the ground truth from stdin
  run_stdin "$WORK/gt.tsv" vpr-evaluate -q --ground-truth - "$WORK/r.tsv" -o "$WORK/gt-stdin.json"
  expect_status 0
  # one ranking from stdin, beside one from a file
  run_stdin "$WORK/r.tsv" vpr-evaluate -q -g "$WORK/gt.tsv" - "$WORK/r.tsv" -o "$WORK/rk-stdin.json"
  expect_status 0
  "$PY" - "$WORK" <<'PYEOF' || fail "reading from stdin changed the metrics"
import json, sys
w = sys.argv[1]
a, g, r = (json.load(open(w + f))["rankings"] for f in ("/files.json", "/gt-stdin.json", "/rk-stdin.json"))
for k in ("map", "recall_at", "precision_at", "max_f1", "pr_auc", "per_query"):
    assert a[0][k] == g[0][k] == r[0][k] == r[1][k], k
assert r[0]["label"] == "orb-bf"
PYEOF
  # both from stdin, or two rankings from stdin: usage errors
  run_stdin "$WORK/r.tsv" vpr-evaluate -g - -
  expect_status 2
  expect_no_stdout
  expect_err_contains "stdin"
  run_stdin "$WORK/r.tsv" vpr-evaluate -g "$WORK/gt.tsv" - -
  expect_status 2
  expect_err_contains "stdin"
  # errors in what came from stdin name stdin
  printf 'query/0000003.jpg\tfour\tref/0000003.jpg\t1\t1\t0.1\n' >>"$WORK/r.tsv"
  run_stdin "$WORK/r.tsv" vpr-evaluate -g "$WORK/gt.tsv" -
  expect_status 1
  expect_no_stdout
  expect_err_contains "stdin: line 9: rank 'four'"
  printf 'q\tr\tperhaps\n' >"$WORK/bad.tsv"
  run_stdin "$WORK/bad.tsv" vpr-evaluate -g - "$WORK/r.tsv"
  expect_status 1
  expect_err_contains "stdin: line 1:"
  # vpr-groundtruth: the native file from stdin
  run_stdin "$DATA/corridor/gt.txt" vpr-groundtruth pairs - -o "$WORK/gt2.tsv" --queries-out "$WORK/q2.txt"
  expect_status 0
  cmp -s "$WORK/gt.tsv" "$WORK/gt2.tsv" || fail "pairs from stdin differ from pairs from the file"
  cmp -s "$WORK/q.txt" "$WORK/q2.txt" || fail "the queries from stdin differ"
  run_stdin "$DATA/groundtruth/kitti00/00.txt" vpr-groundtruth kitti-poses - -o "$WORK/k.tsv"
  expect_status 0
  [ "$(grep -c '' "$WORK/k.tsv")" -gt 455 ] || fail "KITTI poses from stdin gave too little"
  printf 'img1 1\nimg2\n' >"$WORK/groups.txt"
  run_stdin "$WORK/groups.txt" vpr-groundtruth groups -
  expect_status 1
  expect_no_stdout
  expect_err_contains "stdin: line 2:"
  # the folder forms do not read stdin
  run_stdin "$WORK/groups.txt" vpr-groundtruth oxford -
  expect_status 2
  expect_no_stdout
}

# VPR-Bench index lists: write the corridor's gt.txt (names) as indices into query.txt / ref.txt
# (entry k of a list = index k), convert it back with the lists, and compare with the names.
case_vprbench_indices() {
  corridor_gt
  awk 'FNR == 1 { f++ } /^#/ || !NF { next }
       f == 1 { q[$1] = nq++; next }
       f == 2 { r[$1] = nr++; next }
       { line = q[$1]; for (i = 2; i <= NF; i++) line = line " " r[$i]; print line }' \
    "$DATA/corridor/query.txt" "$DATA/corridor/ref.txt" "$DATA/corridor/gt.txt" >"$WORK/idx.txt"
  [ "$(wc -l <"$WORK/idx.txt")" -eq 111 ] || fail "the index version of gt.txt has $(wc -l <"$WORK/idx.txt") lines"
  run vpr-groundtruth pairs "$WORK/idx.txt" --query-names "$DATA/corridor/query.txt" \
    --reference-names "$DATA/corridor/ref.txt" -o "$WORK/gt-idx.tsv" --queries-out "$WORK/q-idx.txt"
  expect_status 0
  cmp -s "$WORK/gt.tsv" "$WORK/gt-idx.tsv" || fail "indices through the lists differ from the names"
  cmp -s "$WORK/q.txt" "$WORK/q-idx.txt" || fail "queries through the lists differ"
  # the folders themselves, sorted as VPR-Bench indexes them
  cd "$DATA/corridor" || fail "no corridor folder"
  run vpr-groundtruth pairs "$WORK/idx.txt" --query-names query --reference-names ref -o "$WORK/gt-dir.tsv"
  cd - >/dev/null || exit 1
  expect_status 0
  cmp -s "$WORK/gt.tsv" "$WORK/gt-dir.tsv" || fail "indices through the folders differ from the names"
  # a list from stdin
  run_stdin "$DATA/corridor/ref.txt" vpr-groundtruth pairs "$WORK/idx.txt" --query-names "$DATA/corridor/query.txt" \
    --reference-names - -o "$WORK/gt-stdin.tsv"
  expect_status 0
  cmp -s "$WORK/gt.tsv" "$WORK/gt-stdin.tsv" || fail "a list from stdin differs"

  # a tiny index file; an index outside its list fails naming the file and the line
  printf 'a.jpg\nb.jpg\n' >"$WORK/tq.txt"
  printf '# refs\nr0.jpg\nr1.jpg\nr2.jpg\n' >"$WORK/tr.txt"
  printf '# q r...\n0 0 2\n1 1\n' >"$WORK/tiny.txt"
  run vpr-groundtruth pairs "$WORK/tiny.txt" --query-names "$WORK/tq.txt" --reference-names "$WORK/tr.txt"
  expect_status 0
  [ "$out" = $'# query\treference\tlabel\na.jpg\tr0.jpg\tgood\na.jpg\tr2.jpg\tgood\nb.jpg\tr1.jpg\tgood' ] || fail "tiny conversion: $out"
  printf '0 0\n\n1 3\n' >"$WORK/tiny-bad.txt"
  run vpr-groundtruth pairs "$WORK/tiny-bad.txt" --query-names "$WORK/tq.txt" --reference-names "$WORK/tr.txt" -o "$WORK/x.tsv"
  expect_status 1
  expect_no_stdout
  expect_err_contains "$WORK/tiny-bad.txt: line 3: reference index 3 is outside $WORK/tr.txt (3 names, 0..2)"
  [ ! -e "$WORK/x.tsv" ] || fail "a failed run left its output"
  printf '2 0\n' >"$WORK/tiny-bad.txt"
  run vpr-groundtruth pairs "$WORK/tiny-bad.txt" --query-names "$WORK/tq.txt" --reference-names "$WORK/tr.txt"
  expect_status 1
  expect_err_contains "line 1: query index 2 is outside"

  # usage: both lists, pairs only, no --prefix with lists, one stdin
  run vpr-groundtruth pairs "$WORK/tiny.txt" --query-names "$WORK/tq.txt"
  expect_status 2
  run vpr-groundtruth groups "$WORK/tiny.txt" --query-names "$WORK/tq.txt" --reference-names "$WORK/tr.txt"
  expect_status 2
  run vpr-groundtruth pairs "$WORK/tiny.txt" --query-names "$WORK/tq.txt" --reference-names "$WORK/tr.txt" --prefix x/
  expect_status 2
  run vpr-groundtruth pairs "$WORK/tiny.txt" --drop-out-of-range
  expect_status 2
  run_stdin "$WORK/tiny.txt" vpr-groundtruth pairs - --query-names - --reference-names "$WORK/tr.txt"
  expect_status 2
  expect_err_contains "stdin"

  # the real GardensPointWalking list: 200 queries; generated lists of the right length
  local gp="$DATA/groundtruth/vprbench/GardensPointWalking_gt.txt" nref want_q want_p
  nref=$(awk '!/^#/ && NF { for (i = 2; i <= NF; i++) if ($i + 1 > n) n = $i + 1 } END { print n }' "$gp")
  want_q=$(awk '!/^#/ && NF { n++ } END { print n }' "$gp")
  want_p=$(awk '!/^#/ && NF { delete s; for (i = 2; i <= NF; i++) if (!s[$i]++) n++ } END { print n }' "$gp")
  [ "$want_q" -eq 200 ] || fail "GardensPointWalking has $want_q queries, expected 200"
  awk 'BEGIN { for (i = 0; i < 200; i++) printf "query/Image%03d.jpg\n", i }' >"$WORK/gp-q.txt"
  awk -v n="$nref" 'BEGIN { for (i = 0; i < n; i++) printf "ref/Image%03d.jpg\n", i }' >"$WORK/gp-r.txt"
  run vpr-groundtruth pairs "$gp" --query-names "$WORK/gp-q.txt" --reference-names "$WORK/gp-r.txt" \
    -o "$WORK/gp.tsv" --queries-out "$WORK/gp-queries.txt"
  expect_status 0
  expect_err_contains "$want_q queries, $want_p positives"
  cmp -s "$WORK/gp-q.txt" "$WORK/gp-queries.txt" || fail "GardensPointWalking queries not in index order"
  [ "$(grep -vc '^#' "$WORK/gp.tsv")" -eq "$want_p" ] || fail "gp.tsv pairs differ from the awk count $want_p"
  grep -q $'^query/Image005.jpg\tref/Image007.jpg\tgood$' "$WORK/gp.tsv" || fail "query 5 lacks ref 7"
  # with 200 references (VPR-Bench's ref/ folder size) the list's indices 200 and 201 are outside
  head -n 200 "$WORK/gp-r.txt" >"$WORK/gp-r200.txt"
  run vpr-groundtruth pairs "$gp" --query-names "$WORK/gp-q.txt" --reference-names "$WORK/gp-r200.txt" -o "$WORK/gp200.tsv"
  expect_status 1
  expect_err_contains "$gp: line 201: reference index 200 is outside $WORK/gp-r200.txt (200 names, 0..199)"
  local beyond
  beyond=$(awk '!/^#/ && NF { for (i = 2; i <= NF; i++) if ($i >= 200) n++ } END { print n + 0 }' "$gp")
  run vpr-groundtruth pairs "$gp" --query-names "$WORK/gp-q.txt" --reference-names "$WORK/gp-r200.txt" -o "$WORK/gp200.tsv" \
    --drop-out-of-range
  expect_status 0
  expect_err_contains "dropped 0 lines whose query index is beyond"
  expect_err_contains "and $beyond reference indices beyond"
  expect_err_contains "200 queries, $((want_p - beyond)) positives"
}

run_case "$@"
