#!/usr/bin/env bash
# CLI tests of vpr-verify (docs/vpr-verify.md) on the real corridor images (tests/data/corridor):
# a bf ranking re-scored by verification, streaming, threads, and every error path with its exit code.
. "$(dirname "$0")/lib.sh"
DATA="$VPR_SRC/tests/data"
PY=${VPR_PYTHON:-python3}
[ -n "$PY" ] || PY=python3

# ORB sets of the corridor references and queries and a bf ranking of the top 5 (cached per case).
# The images are 160 x 120: at the paper's 10% few descriptors match, so both stages match within 40.
# corridor_ranking [N]: the first N images of each traversal only (default: all 111).
corridor_ranking() {
  [ -s "$WORK/rank.tsv" ] && return
  local n=${1:-111} set
  for set in ref query; do
    (cd "$DATA/corridor" && grep -v '^#' $set.txt | head -n "$n" | vpr-extract -q --list - -o "$WORK/$set.vprs") ||
      fail "extracting the corridor images failed"
  done
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/db.vpri" || fail "vpr-index failed"
  vpr-query -q -i "$WORK/db.vpri" --threshold 40 --top 5 "$WORK/query.vprs" -o "$WORK/rank.tsv" || fail "vpr-query failed"
}

verify() { vpr-verify --queries "$WORK/query.vprs" --database "$WORK/ref.vprs" "$@"; }
first_reference() { grep -v '^#' "$WORK/rank.tsv" | awk -F'\t' '$3 != "-" { print $3; exit }'; }

case_help() {
  run vpr-verify --help
  expect_status 0
  for opt in --queries --database --top --model --estimator --threshold --threshold-ratio --ratio --with-cues \
    --inlier-px --confidence --max-iterations --camera --score --min-inliers --label --output; do
    expect_out_contains "$opt"
  done
}

case_bad_usage() {
  # The small example set as both sets: usage is checked before (or without) any real work.
  verify() { vpr-verify --queries "$EXAMPLES/valid/orb256.vprs" --database "$EXAMPLES/valid/orb256.vprs" "$@"; }
  printf '# query\trank\treference\tscore\n' >"$WORK/rank.tsv"
  run verify "$WORK/rank.tsv" -o "$WORK/ok.tsv"
  expect_status 0
  run vpr-verify "$WORK/rank.tsv"
  expect_status 2
  expect_err_contains "--queries is required"
  run verify --model sim3 "$WORK/rank.tsv"
  expect_status 2
  expect_err_contains "--model: 'sim3' is not one of homography | fundamental | essential | affine"
  run verify --model essential "$WORK/rank.tsv"
  expect_status 2
  expect_err_contains "--model essential needs --camera fx,fy,cx,cy"
  run verify --model essential --camera 100,100,80 "$WORK/rank.tsv"
  expect_status 2
  expect_err_contains "--camera: '100,100,80' is not fx,fy,cx,cy"
  run verify --camera 100,100,80,60 "$WORK/rank.tsv"
  expect_status 2
  expect_err_contains "--camera is for --model essential"
  run verify --model essential --camera 1e-300,1e-300,320,240 "$WORK/rank.tsv"
  expect_status 2
  expect_err_contains "--camera '1e-300,1e-300,320,240': fx = 1e-300 is out of range [1, 1e6]"
  for bad in "--confidence 1" "--inlier-px 0" "--max-iterations 0" "--ratio 1.5" "--threshold-ratio 2" \
    "--score votes" "--estimator lmeds" "--top -1"; do
    # shellcheck disable=SC2086
    run verify $bad "$WORK/rank.tsv" -o "$WORK/v.tsv"
    [ "$status" -eq 2 ] || fail "$bad: expected exit 2, got $status; stderr: $err"
  done
  run vpr-verify --queries - --database "$WORK/ref.vprs" -
  expect_status 2
  expect_err_contains "only one of the ranking, --queries and --database can come from stdin"
  [ ! -e "$WORK/v.tsv" ] || fail "a refused run left its output"
}

# Re-scored on the corridor: a valid ranking, matches = inliers = score, sorted, the metadata and the
# history of the run; vpr-evaluate reads it; a pipe gives the same lines as a file.
case_corridor() {
  corridor_ranking
  run verify --model homography --threshold 40 --min-inliers 4 "$WORK/rank.tsv" -o "$WORK/v.tsv"
  expect_status 0
  expect_err_contains "111 queries, 554 pairs verified"
  "$PY" - "$WORK/v.tsv" "$WORK/rank.tsv" <<'PYEOF' || fail "malformed verified ranking"
import json, sys
lines = open(sys.argv[1]).read().splitlines()
meta = json.loads(lines[0][2:])
v = meta["verify"]
assert v["model"] == "homography" and v["estimator"] == "usac" and v["top"] == 10, v
assert v["min_inliers"] == 4 and v["threshold"] == 40 and v["with_cues"] is False and v["inlier_px"] == 2, v
assert meta["method"] == "bf", meta["method"]
assert meta["history"][-1]["program"] == "vpr-verify" and meta["history"][-1]["details"]["model"] == "homography"
assert meta["history"][0]["program"] == "vpr-extract"
assert lines[1] == "# query\trank\treference\tscore\tmatches\tseconds"
inp = {}
for l in open(sys.argv[2]).read().splitlines()[2:]:
    q, rank, ref = l.split("\t")[:3]
    inp.setdefault(q, set()).add(ref)
by = {}
kept = 0
for l in lines[2:]:
    q, rank, ref, score, matches, sec = l.split("\t")
    by.setdefault(q, []).append((int(rank), ref, score, matches))
for q, items in by.items():
    if items[0][1] == "-":
        continue
    assert [r for r, *_ in items] == list(range(len(items))), q
    scores = [float(s) for _, _, s, _ in items]
    assert scores == sorted(scores, reverse=True), q
    for _, ref, s, m in items:
        assert float(s) == int(m) >= 4, (q, ref, s, m)
        assert ref in inp[q], (q, ref)
        kept += 1
assert len(by) == 111 and kept > 100, (len(by), kept)
PYEOF
  vpr-groundtruth pairs "$DATA/corridor/gt.txt" -o "$WORK/gt.tsv" || fail "vpr-groundtruth failed"
  run vpr-evaluate --ground-truth "$WORK/gt.tsv" "$WORK/v.tsv"
  expect_status 0
  cat "$WORK/rank.tsv" | verify --model homography --threshold 40 --min-inliers 4 -o "$WORK/p.tsv" ||
    fail "from a pipe failed"
  cmp -s <(grep -v '^#' "$WORK/v.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/p.tsv" | cut -f1-5) ||
    fail "a pipe gives other lines than a file"
  # The other models and the options run; --with-cues on a set without cues is the same matching.
  for m in fundamental affine "essential --camera 120,120,80,60"; do
    # shellcheck disable=SC2086
    verify -q --model $m --threshold 40 --ratio 0.8 --top 2 "$WORK/rank.tsv" -o "$WORK/m.tsv" || fail "--model $m failed"
    [ "$(grep -vc '^#' "$WORK/m.tsv")" -ge 111 ] || fail "--model $m: a query is missing"
  done
  verify -q --model homography --threshold 40 --min-inliers 4 --with-cues --score fraction "$WORK/rank.tsv" -o "$WORK/c.tsv" ||
    fail "--with-cues failed"
  cmp -s <(grep -v '^#' "$WORK/v.tsv" | cut -f1,3,5) <(grep -v '^#' "$WORK/c.tsv" | cut -f1,3,5) ||
    fail "--with-cues without cues changed the matches"
}

case_threads_agree() {
  corridor_ranking 40
  verify -q -t 1 --seed 3 --threshold 40 "$WORK/rank.tsv" -o "$WORK/t1.tsv" || fail "-t 1 failed"
  verify -q -t 3 --seed 3 --threshold 40 "$WORK/rank.tsv" -o "$WORK/t3.tsv" || fail "-t 3 failed"
  cmp -s <(grep -v '^#' "$WORK/t1.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/t3.tsv" | cut -f1-5) ||
    fail "-t 3 verifies differently from -t 1"
  cmp -s <(grep -v "^#" "$WORK/t3.tsv" | cut -f1 | uniq) <(grep -v "^#" "$DATA/corridor/query.txt" | head -n 40) ||
    fail "queries not in input order"
}

# Every failure is exit 1 with a message naming the file, and leaves no output.
case_errors() {
  corridor_ranking 20
  # An image of the ranking absent from a set.
  sed "s#\t$(first_reference)\t#\tref/nope.jpg\t#" "$WORK/rank.tsv" >"$WORK/absent.tsv"
  grep -q 'ref/nope.jpg' "$WORK/absent.tsv" || fail "no reference replaced"
  run verify "$WORK/absent.tsv" -o "$WORK/v.tsv"
  expect_status 1
  expect_err_contains "absent.tsv: reference image 'ref/nope.jpg' is not in $WORK/ref.vprs"
  sed '3s#^query/0000000.jpg#query/zzz.jpg#' "$WORK/rank.tsv" >"$WORK/q.tsv"
  run verify "$WORK/q.tsv" -o "$WORK/v.tsv"
  expect_status 1
  expect_err_contains "query image 'query/zzz.jpg' is not in $WORK/query.vprs"
  # Q and DB of different layouts.
  vpr-augment -q --cue kc:9x9 --weight 2 "$WORK/query.vprs" -o "$WORK/query.kc.vprs" || fail "augment"
  run vpr-verify --queries "$WORK/query.kc.vprs" --database "$WORK/ref.vprs" "$WORK/rank.tsv" -o "$WORK/v.tsv"
  expect_status 1
  expect_err_contains "query.kc.vprs: descriptor layout orb 256 bits + kc:9x9,weight=2"
  expect_err_contains "differs from the database's orb 256 bits = 256 stored bits"
  # A malformed, a truncated ranking; a missing set.
  printf '# query\trank\treference\tscore\nquery/0000000.jpg\tx\tref/0000000.jpg\t1\n' >"$WORK/bad.tsv"
  run verify "$WORK/bad.tsv" -o "$WORK/v.tsv"
  expect_status 1
  expect_err_contains "bad.tsv: line 2: rank 'x' is not a non-negative integer"
  head -c -1 "$WORK/rank.tsv" >"$WORK/cut.tsv"
  run verify "$WORK/cut.tsv" -o "$WORK/v.tsv"
  expect_status 1
  expect_err_contains "cut.tsv: truncated"
  run vpr-verify --queries "$WORK/none.vprs" --database "$WORK/ref.vprs" "$WORK/rank.tsv" -o "$WORK/v.tsv"
  expect_status 1
  expect_err_contains "none.vprs"
  [ ! -e "$WORK/v.tsv" ] || fail "a failed run left its output"
}

run_case "$@"
