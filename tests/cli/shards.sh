#!/usr/bin/env bash
# CLI tests of sharded indexes (vpr-index --shard/--shards, formats/index.md sec. 2.1) and vpr-merge
# (docs/vpr-merge.md) on the real corridor images (tests/data/corridor): 111 references in 3 shards.
. "$(dirname "$0")/lib.sh"
DATA="$VPR_SRC/tests/data"

# All 111 references (not with the argument "queries"); every sixth query (19), to keep the test short.
corridor_sets() {
  grep -v '^#' "$DATA/corridor/query.txt" | awk -v d="$DATA/corridor/" 'NR % 6 == 1 { print d $0 }' >"$WORK/q.txt"
  vpr-extract -q --list "$WORK/q.txt" -o "$WORK/query.vprs" || fail "extracting the corridor queries failed"
  [ "${1:-}" = queries ] && return
  (cd "$DATA/corridor" && vpr-extract -q --list ref.txt -o "$WORK/ref.vprs") || fail "extracting the corridor references failed"
}

data() { grep -v '^#' "$1" | cut -f1-5; }

# Unsharded and 3 shards (--shards) of one spec, each queried with every option set given after
# the spec (one word-split string each; none: no options), merged; the data lines must be equal byte
# for byte.
expect_merged_equal() {
  local spec=$1 i opts
  shift
  [ $# -gt 0 ] || set -- ""
  run vpr-index -q -m "$spec" "$WORK/ref.vprs" -o "$WORK/all.vpri"
  expect_status 0
  run vpr-index -q -m "$spec" --shards 3 "$WORK/ref.vprs" -o "$WORK/db"
  expect_status 0
  for opts in "$@"; do
    # shellcheck disable=SC2086 # an option set is word-split on purpose
    vpr-query -q -t 1 -i "$WORK/all.vpri" "$WORK/query.vprs" --threshold 40 $opts -o "$WORK/all.tsv" || fail "$spec: query"
    for i in 0 1 2; do
      # shellcheck disable=SC2086
      vpr-query -q -t 1 -i "$WORK/db-$i-of-3.vpri" "$WORK/query.vprs" --threshold 40 $opts -o "$WORK/r$i.tsv" ||
        fail "$spec $opts: shard $i"
    done
    local top=()
    [[ $opts == --top* ]] && read -ra top <<<"$opts"
    run vpr-merge "$WORK/r2.tsv" "$WORK/r0.tsv" "$WORK/r1.tsv" "${top[@]}" -o "$WORK/merged.tsv"
    expect_status 0
    expect_err_contains "3 shards, 19 queries"
    [ "$(data "$WORK/all.tsv" | wc -l)" -gt 19 ] || fail "$spec $opts: too few pairs to compare"
    cmp -s <(data "$WORK/all.tsv") <(data "$WORK/merged.tsv") ||
      fail "$spec $opts: merged != unsharded: $(diff <(data "$WORK/all.tsv") <(data "$WORK/merged.tsv") | head -5)"
  done
}

case_merged_equals_unsharded() {
  corridor_sets
  expect_merged_equal bf "" "--score nearest" "--top 5"  # --top on the shards and after merging
  # The metadata: the shard of each input, merged into `merged`; the time sums.
  head -1 "$WORK/r1.tsv" |
    grep -q '"shard":{"content":"[0-9a-f]\{8\}","count":3,"digest":"[0-9a-f]\{8\}","first":37,"images":111,"index":1}' ||
    fail "shard 1's ranking lacks its shard: $(head -1 "$WORK/r1.tsv" | cut -c1-300)"
  python3 - "$WORK" <<'PYEOF' || fail "merged metadata"
import json, sys
w = sys.argv[1]
meta = lambda f: json.loads(open(f).readline()[2:])
m = meta(w + "/merged.tsv")
assert "shard" not in m and "index" not in m, m.keys()
g = m["merged"]
assert g["shards"] == 3 and g["images"] == 111 and len(g["inputs"]) == 3, g
assert g["index"] == [w + "/db-%d-of-3.vpri" % i for i in range(3)], g["index"]
shard_builds = [meta(w + "/r%d.tsv" % i)["build_seconds"] for i in range(3)]
assert g["build_seconds"] == shard_builds and abs(m["build_seconds"] - sum(shard_builds)) < 1e-9
def seconds(f):
    s = {}
    for line in open(f):
        if not line.startswith("#"):
            c = line.rstrip("\n").split("\t")
            s[c[0]] = float(c[5])
    return s
parts = [seconds(w + "/r%d.tsv" % i) for i in range(3)]
merged = seconds(w + "/merged.tsv")
for q, v in merged.items():
    assert abs(v - sum(p[q] for p in parts)) < 1e-9, q
assert abs(g["parallel_seconds"] - max(b + sum(p.values()) for b, p in zip(shard_builds, parts))) < 1e-9
PYEOF
  # --shard I/N builds the same blocks as --shards N.
  for i in 0 2; do
    vpr-index -q -m bf --shard "$i/3" "$WORK/ref.vprs" -o "$WORK/one.vpri" || fail "--shard $i/3"
    cmp -s <(vpr-inspect --summary --json "$WORK/one.vpri" | grep -v 'build_seconds\|"file"') \
      <(vpr-inspect --summary --json "$WORK/db-$i-of-3.vpri" | grep -v 'build_seconds\|"file"') ||
      fail "--shard $i/3 differs from --shards 3"
  done
  expect_merged_equal mih
  expect_merged_equal lsh
  run vpr-index -q --train-vocabulary -m bow:k=6,levels=3 "$WORK/ref.vprs" -o "$WORK/voc.vprv"
  expect_status 0
  expect_merged_equal "bow:vocabulary=$WORK/voc.vprv" "" "--score associations"
}

# vpr-merge ARGS... must fail (exit 1) with MESSAGE on stderr and write nothing.
expect_refused() {
  local message=$1
  shift
  run vpr-merge "$@" -o "$WORK/m.tsv"
  expect_status 1
  expect_err_contains "$message"
  [ ! -e "$WORK/m.tsv" ] || fail "a refused merge left an output"
}

case_merge_refusals() {
  corridor_sets
  local i
  vpr-index -q -m bf --shards 3 "$WORK/ref.vprs" -o "$WORK/db" || fail "shards"
  vpr-index -q -m bf --shards 3 "$WORK/query.vprs" -o "$WORK/other" || fail "other shards"
  vpr-index -q -m bf "$WORK/ref.vprs" -o "$WORK/all.vpri" || fail "index"
  for i in 0 1 2; do
    vpr-query -q -t 1 -i "$WORK/db-$i-of-3.vpri" "$WORK/query.vprs" --threshold 40 -o "$WORK/r$i.tsv" || fail "query $i"
  done
  vpr-query -q -t 1 -i "$WORK/other-1-of-3.vpri" "$WORK/query.vprs" --threshold 40 -o "$WORK/other1.tsv" || fail "other"
  vpr-query -q -t 1 -i "$WORK/db-1-of-3.vpri" "$WORK/query.vprs" --threshold 41 -o "$WORK/t41.tsv" || fail "t41"
  vpr-query -q -t 1 -i "$WORK/db-1-of-3.vpri" "$WORK/query.vprs" --threshold 40 --score nearest -o "$WORK/near.tsv" || fail "near"
  vpr-query -q -t 1 -i "$WORK/db-1-of-3.vpri" "$WORK/ref.vprs" --threshold 40 -o "$WORK/refq.tsv" || fail "refq"
  vpr-query -q -t 1 -i "$WORK/all.vpri" "$WORK/query.vprs" --threshold 40 -o "$WORK/all.tsv" || fail "all"
  head -1 "$WORK/all.tsv" | grep -q '"shard"' && fail "an unsharded ranking has shard metadata"
  local r0=$WORK/r0.tsv r1=$WORK/r1.tsv r2=$WORK/r2.tsv
  expect_refused "shard 2 of 3 is missing" "$r0" "$r1"
  expect_refused "$r1: shard 1 given twice (also $r1)" "$r0" "$r1" "$r1" "$r2"
  expect_refused "$WORK/other1.tsv: shard 1 of 3 of a database of 19 images with digest" "$r0" "$WORK/other1.tsv" "$r2"
  expect_refused "(shards of different databases or shard counts)" "$r0" "$WORK/other1.tsv" "$r2"
  expect_refused "$WORK/t41.tsv: threshold 41 differs from $r0's 40" "$r0" "$WORK/t41.tsv" "$r2"
  expect_refused "$WORK/near.tsv: score \"nearest\" differs" "$r0" "$WORK/near.tsv" "$r2"
  # Other queries (other names): found query by query, before the digests at the end.
  expect_refused "$WORK/refq.tsv: query 0 is " "$r0" "$WORK/refq.tsv" "$r2"
  expect_refused "$WORK/all.tsv: not the ranking of a shard" "$r0" "$WORK/all.tsv" "$r2"
  expect_err_contains "split into 2 or more"
  head -50 "$r1" >"$WORK/short.tsv"
  expect_refused "$WORK/short.tsv ends after" "$r0" "$WORK/short.tsv" "$r2"
  run vpr-merge
  expect_status 2
  run vpr-merge - - -o "$WORK/m.tsv"
  expect_status 2
  expect_err_contains "only one ranking can come from stdin"
  # The merge of all three is fine, the shards given in any order.
  run vpr-merge "$r2" "$r1" "$r0" -o "$WORK/m.tsv"
  expect_status 0
  cmp -s <(data "$WORK/all.tsv") <(data "$WORK/m.tsv") || fail "3 shards: merged != unsharded"
}

# Shards that do not belong together, each built from real shards: refused naming both files,
# nothing written (formats/ranking.md sec. 4: every key that changes what a score means is compared).
case_merge_mixed_meanings() {
  corridor_sets
  local i r0=$WORK/r0.tsv r1=$WORK/r1.tsv r2=$WORK/r2.tsv
  vpr-index -q -m bf --shards 3 "$WORK/ref.vprs" -o "$WORK/db" || fail "shards"
  for i in 0 1 2; do
    vpr-query -q -t 1 -i "$WORK/db-$i-of-3.vpri" "$WORK/query.vprs" --threshold 40 -o "$WORK/r$i.tsv" || fail "query $i"
  done
  # Shard 0's block labelled shard 1: its `first` breaks the shard rule; with `first` edited too,
  # its references are shard 0's.
  sed '1s/"first":0,\("images":111,\)"index":0/"first":0,\1"index":1/' "$r0" >"$WORK/fake1.tsv"
  expect_refused "$WORK/fake1.tsv: metadata: shard 1 of 3 over 111 images holds positions 37 to 74 (exclusive), not from 0" \
    "$r0" "$WORK/fake1.tsv" "$r2"
  sed '1s/"first":0,\("images":111,\)"index":0/"first":37,\1"index":1/' "$r0" >"$WORK/fake1.tsv"
  expect_refused "$WORK/fake1.tsv: query '" "$r0" "$WORK/fake1.tsv" "$r2"
  expect_err_contains "' is also ranked by $r0 (shard 0)"
  # Another database with the same names (the references with fewer features): the content differs.
  (cd "$DATA/corridor" && vpr-extract -q -n 300 --list ref.txt -o "$WORK/ref300.vprs") || fail "extracting"
  vpr-index -q -m bf --shards 3 "$WORK/ref300.vprs" -o "$WORK/db300" || fail "other shards"
  vpr-query -q -t 1 -i "$WORK/db300-1-of-3.vpri" "$WORK/query.vprs" --threshold 40 -o "$WORK/o1.tsv" || fail "o1"
  expect_refused "$WORK/o1.tsv: shard 1 of 3 of a database of 111 images with digest" "$r0" "$WORK/o1.tsv" "$r2"
  expect_err_contains "(shards of different databases or shard counts)"
  # Other queries with the same names.
  vpr-extract -q -n 300 --list "$WORK/q.txt" -o "$WORK/query300.vprs" || fail "extracting the queries"
  vpr-query -q -t 1 -i "$WORK/db-1-of-3.vpri" "$WORK/query300.vprs" --threshold 40 -o "$WORK/q1.tsv" || fail "q1"
  expect_refused "$WORK/q1.tsv: queries_digest " "$r0" "$WORK/q1.tsv" "$r2"
  # Cut at another --top.
  vpr-query -q -t 1 -i "$WORK/db-1-of-3.vpri" "$WORK/query.vprs" --threshold 40 --top 5 -o "$WORK/top5.tsv" || fail "top"
  expect_refused "$WORK/top5.tsv: top 5 differs from $r0's 0" "$r0" "$WORK/top5.tsv" "$r2"
  # One verified shard among unverified ones; shards verified with different models.
  for i in 0 1 2; do
    vpr-verify -q -t 1 "$WORK/r$i.tsv" --queries "$WORK/query.vprs" --database "$WORK/ref.vprs" -o "$WORK/v$i.tsv" ||
      fail "verify $i"
  done
  vpr-verify -q -t 1 "$r1" --queries "$WORK/query.vprs" --database "$WORK/ref.vprs" --model homography \
    -o "$WORK/h1.tsv" || fail "verify homography"
  expect_refused "$WORK/v1.tsv: verify {" "$r0" "$WORK/v1.tsv" "$r2"
  expect_err_contains "differs from $r0's (absent)"
  expect_refused "$WORK/h1.tsv: verify {" "$WORK/v0.tsv" "$WORK/h1.tsv" "$WORK/v2.tsv"
  run vpr-merge "$WORK/v0.tsv" "$WORK/v1.tsv" "$WORK/v2.tsv" -o "$WORK/m.tsv"
  expect_status 0
  # Shards cut alike merge to the same cut: --top 5 on the shards gives at most 5, even with -k 10.
  for i in 0 2; do
    vpr-query -q -t 1 -i "$WORK/db-$i-of-3.vpri" "$WORK/query.vprs" --threshold 40 --top 5 -o "$WORK/t$i.tsv" || fail "top"
  done
  run vpr-merge "$WORK/t0.tsv" "$WORK/top5.tsv" "$WORK/t2.tsv" -k 10 -o "$WORK/m.tsv"
  expect_status 0
  head -1 "$WORK/m.tsv" | grep -q '"top":5' || fail "the merged ranking's top is not 5"
  [ "$(data "$WORK/m.tsv" | awk -F'\t' '$2 >= 5' | wc -l)" = 0 ] || fail "a merged query has more than 5 references"
}

# Messages: inputs read twice must be regular files; a folder as the --shards prefix. Queries of a
# shard's index stream from stdin as from a file: the queries digest comes after the last query.
case_shard_messages() {
  corridor_sets queries
  run bash -c 'cat "$1" | vpr-index -m bf --shards 2 /dev/stdin -o "$2/x"' _ "$WORK/query.vprs" "$WORK"
  expect_status 2
  expect_err_contains "/dev/stdin: a sharded index reads its inputs twice: give regular files, not a pipe or device"
  mkdir "$WORK/out"
  for out in "$WORK/out/" "$WORK/out"; do
    run vpr-index -m bf --shards 2 "$WORK/query.vprs" -o "$out"
    expect_status 2
    expect_err_contains "is a folder; -o is the prefix of the shard files PREFIX-I-of-N.vpri"
  done
  [ -z "$(ls -A "$WORK/out")" ] || fail "a refused --shards run wrote $(ls -A "$WORK/out")"
  vpr-index -q -m bf --shards 2 "$WORK/query.vprs" -o "$WORK/out/db" || fail "shards"
  run bash -c 'cat "$1" | vpr-query -q -i "$2" - -o "$3"' _ "$WORK/query.vprs" "$WORK/out/db-0-of-2.vpri" "$WORK/pipe.tsv"
  expect_status 0
  vpr-query -q -i "$WORK/out/db-0-of-2.vpri" "$WORK/query.vprs" -o "$WORK/file.tsv" || fail "query from a file"
  cmp -s <(grep -v '^#' "$WORK/pipe.tsv" | cut -f1-5) <(grep -v '^#' "$WORK/file.tsv" | cut -f1-5) ||
    fail "a shard's queries from a pipe rank unlike from a file"
  [ "$(tail -1 "$WORK/pipe.tsv")" = "$(tail -1 "$WORK/file.tsv")" ] || fail "the queries digests differ"
  tail -1 "$WORK/pipe.tsv" | grep -q '^#= {"queries_digest":"[0-9a-f]\{8\}"}$' ||
    fail "no summary line: $(tail -1 "$WORK/pipe.tsv")"
  vpr-index -q -m bf --shards 1 "$WORK/query.vprs" -o "$WORK/one" || fail "--shards 1"
  vpr-query -q -i "$WORK/one-0-of-1.vpri" "$WORK/query.vprs" -o "$WORK/one.tsv" || fail "query --shards 1"
  run vpr-merge "$WORK/one.tsv" -o "$WORK/m.tsv"
  expect_status 1
  expect_err_contains "the ranking of a whole database needs no merge"
}

# vpr-merge holds a small buffer per input, not the 1 MiB line limit: 400 shard rankings of about
# 1 KB each (one real shard's metadata, renumbered) merge within 100 MB of peak memory.
case_merge_memory() {
  corridor_sets queries
  vpr-index -q -m bf --shards 400 "$WORK/query.vprs" -o "$WORK/db" || fail "shards"
  vpr-query -q -t 1 -i "$WORK/db-0-of-400.vpri" "$WORK/query.vprs" --no-history -o "$WORK/r.tsv" || fail "query"
  python3 - "$WORK" <<'PYEOF' || fail "merge memory"
import json, resource, subprocess, sys
w = sys.argv[1]
lines = open(w + "/r.tsv").read().splitlines(True)
meta = json.loads(lines[0][2:])
n, names = 400, []
for i in range(n):
    meta["shard"].update(index=i, first=i * 19 // n)
    names.append("%s/s%d.tsv" % (w, i))
    with open(names[-1], "w") as f:
        f.write("#! " + json.dumps(meta) + "\n" + "".join(lines[1:]))
subprocess.run(["vpr-merge", "-q", "-o", w + "/m.tsv"] + names, check=True)
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss // 1024
assert peak < 100, "vpr-merge of %d rankings peaked at %d MB" % (n, peak)
PYEOF
}

case_shard_usage() {
  corridor_sets queries
  local bad
  for bad in 4/4 x 1 /4 1/ 0/0 -1/4 "0/2000000"; do
    run vpr-index -m bf --shard "$bad" "$WORK/query.vprs" -o "$WORK/x.vpri"
    expect_status 2
    expect_err_contains "--shard"
  done
  for bad in 0 2000000; do
    run vpr-index -m bf --shards "$bad" "$WORK/query.vprs" -o "$WORK/x"
    expect_status 2
    expect_err_contains "the shard count must be in 1..1048576"
  done
  run vpr-index -m bf --shard 0/2 --shards 2 "$WORK/query.vprs" -o "$WORK/x.vpri"
  expect_status 2
  expect_err_contains "not both"
  run vpr-index -m bf --shard 0/2 - -o "$WORK/x.vpri"
  expect_status 2
  expect_err_contains "not stdin"
  run vpr-index -m bf --shards 2 "$WORK/query.vprs"
  expect_status 2
  expect_err_contains "give -o"
  run vpr-index -m bow --train-vocabulary --shard 0/2 "$WORK/query.vprs" -o "$WORK/x.vprv"
  expect_status 2
  [ ! -e "$WORK/x.vpri" ] || fail "a refused run left an index"
  # More shards than images: empty shards are valid indexes.
  run vpr-index -q -m bf --shards 20 "$WORK/query.vprs" -o "$WORK/many"
  expect_status 0
  vpr-inspect --summary --json "$WORK/many-0-of-20.vpri" | grep -q '^  "images": 0,' || fail "shard 0 of 20 is not empty"
  vpr-inspect --summary --json "$WORK/many-19-of-20.vpri" | grep -q '^  "images": 1,' || fail "shard 19 of 20 has not one image"
}

# --shards N writes all N files or none: shard 1's name is a folder, so its file cannot be created
# after shard 0 was built and written; neither shard 0 nor 2 may appear, nor a temporary file.
case_shards_all_or_nothing() {
  corridor_sets queries
  mkdir "$WORK/out" "$WORK/out/db-1-of-3.vpri"
  run vpr-index -q -m bf --shards 3 "$WORK/query.vprs" -o "$WORK/out/db"
  expect_status 1
  expect_err_contains "db-1-of-3.vpri: is a directory"
  [ "$(ls -A "$WORK/out")" = db-1-of-3.vpri ] || fail "a failed --shards run left files: $(ls -A "$WORK/out")"
  rmdir "$WORK/out/db-1-of-3.vpri"
  run vpr-index -q -m bf --shards 3 "$WORK/query.vprs" -o "$WORK/out/db"
  expect_status 0
  [ "$(ls -A "$WORK/out" | tr '\n' ' ')" = "db-0-of-3.vpri db-1-of-3.vpri db-2-of-3.vpri " ] ||
    fail "--shards 3 wrote $(ls -A "$WORK/out")"
  # The shards wait for the commit closed: more of them than the process may hold open descriptors.
  mkdir "$WORK/many"
  (ulimit -n 32 && vpr-index -q -m bf --shards 100 "$WORK/query.vprs" -o "$WORK/many/db") ||
    fail "--shards 100 with 32 file descriptors failed"
  [ "$(find "$WORK/many" -name 'db-*-of-100.vpri' | wc -l)" = 100 ] || fail "--shards 100 did not write 100 files"
}

run_case "$@"
