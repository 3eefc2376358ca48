#!/usr/bin/env bash
# The scale test (docs/performance.md "Scale"; not run by ctest): a generated database of
# IMAGES x PER_IMAGE random 256-bit descriptors (default 10,000 x 1,000 = 10 million) with QUERIES
# planted near-duplicate queries (tests/bench/scale_data.cpp), indexed and queried with each of
# METHODS through the real vpr-index and vpr-query under /usr/bin/time -v (Debian package `time`).
# Prints, per method, the index build's and the queries' wall time and peak resident memory, the
# index file size and the milliseconds per query, and fails unless every query ranks its planted
# image first with its descriptors matched (all by bf, half or more by the approximate methods).
#
#   tests/bench/scale.sh [BUILD_DIR]        # variables: IMAGES PER_IMAGE QUERIES METHODS THREADS OUT KEEP
#
# Sharded (docs/scale.md): SHARDS=N builds each method's index as N shards one at a time (vpr-index
# --shard I/N, then the queries against it, then the shard index is removed), measuring each, then
# merges the N rankings (vpr-merge) and checks the merged one. REAL=1 generates real-derived
# descriptors instead (scale_data --real: jittered copies of the repository's real ORB descriptors);
# their queries have no planted answer, so only the rankings' completeness is checked.
#
# Needs about 1.2 GB of disk in OUT (the set and one index at a time) and, at 10 million
# descriptors, a few GB of memory (the numbers are what this measures).
set -euo pipefail
BUILD=$(cd "${1:-build}" && pwd)
IMAGES=${IMAGES:-10000}
PER_IMAGE=${PER_IMAGE:-1000}
QUERIES=${QUERIES:-10}
METHODS=${METHODS:-bf mih hbst}
THREADS=${THREADS:-2}
OUT=${OUT:-${TMPDIR:-/tmp}/vpr-scale}
KEEP=${KEEP:-}
SHARDS=${SHARDS:-}
REAL=${REAL:-}
TIME=/usr/bin/time
[ -x "$TIME" ] || { echo "scale.sh: $TIME is missing (apt-get install time)" >&2; exit 1; }
for b in "$BUILD/bench/scale_data" "$BUILD/bin/vpr-index" "$BUILD/bin/vpr-query" "$BUILD/bin/vpr-merge"; do
  [ -x "$b" ] || { echo "scale.sh: $b is missing (build with -DVPR_BUILD_BENCHMARKS=ON)" >&2; exit 1; }
done
mkdir -p "$OUT"
[ -n "$KEEP" ] || trap 'rm -f "$OUT"/db.vprs "$OUT"/queries.vprs "$OUT"/db.*.vpri "$OUT"/shard.*.vpri' EXIT

# measure LABEL CMD...: runs CMD under /usr/bin/time -v; prints LABEL, wall seconds and peak RSS (MB).
measure() {
  local label=$1
  shift
  "$TIME" -v -o "$OUT/time.$label" "$@"
  local wall rss cpu
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ { n = split($2, t, ":"); s = 0; for (i = 1; i <= n; ++i) s = s * 60 + t[i]; print s }' "$OUT/time.$label")
  rss=$(awk -F': ' '/Maximum resident set size/ { printf "%.0f", $2 / 1024 }' "$OUT/time.$label")
  # CPU seconds too: on a shared machine the wall time includes waiting for a core.
  cpu=$(awk -F': ' '/User time|System time/ { s += $2 } END { printf "%.1f", s }' "$OUT/time.$label")
  echo "$label $wall $rss $cpu" >>"$OUT/measures"
  printf '%-14s %9.1f s  %7s MB peak RSS  %7s s CPU\n' "$label" "$wall" "$rss" "$cpu"
}

: >"$OUT/measures"
descriptors=$((IMAGES * PER_IMAGE))
echo "scale: $IMAGES images x $PER_IMAGE descriptors = $descriptors 256-bit descriptors${REAL:+ (real-derived)}, $QUERIES ${REAL:+real-derived }queries, -t $THREADS${SHARDS:+, $SHARDS shards}"
measure generate "$BUILD/bench/scale_data" ${REAL:+--real} "$IMAGES" "$PER_IMAGE" "$QUERIES" "$OUT/db.vprs" "$OUT/queries.vprs"
echo "  descriptor stream: $(($(stat -c %s "$OUT/db.vprs") / 1000000)) MB ($(($(stat -c %s "$OUT/db.vprs") / descriptors)) bytes per descriptor with its keypoint)"

status=0
# Sharded: every shard one at a time (index, file size, queries), then the merge of their rankings.
sharded() {
  local method=$1 i rankings=()
  for ((i = 0; i < SHARDS; i++)); do
    measure "index.$method.$i" "$BUILD/bin/vpr-index" -q -t "$THREADS" -m "$method" --shard "$i/$SHARDS" "$OUT/db.vprs" \
      -o "$OUT/shard.$method.$i.vpri"
    echo "  shard $i index file: $(($(stat -c %s "$OUT/shard.$method.$i.vpri") / 1000000)) MB"
    measure "query.$method.$i" "$BUILD/bin/vpr-query" -t "$THREADS" -i "$OUT/shard.$method.$i.vpri" "$OUT/queries.vprs" \
      -k 5 -o "$OUT/rank.$method.$i.tsv" 2>"$OUT/query.$method.$i.log"
    sed -n 's/^vpr-query: /  /p' "$OUT/query.$method.$i.log"
    rankings+=("$OUT/rank.$method.$i.tsv")
    [ -n "$KEEP" ] || rm -f "$OUT/shard.$method.$i.vpri"
  done
  measure "merge.$method" "$BUILD/bin/vpr-merge" -k 5 "${rankings[@]}" -o "$OUT/rank.$method.tsv" 2>"$OUT/merge.$method.log"
  sed -n 's/^vpr-merge: /  /p' "$OUT/merge.$method.log"
}

for method in $METHODS; do
  if [ -n "$SHARDS" ]; then
    sharded "$method"
    if [ -n "$REAL" ]; then
      # No planted answer: every query must have 5 references, the best with matches.
      awk -F'\t' -v m="$method" '!/^#/ { n[$1]++; if ($2 == 0 && $5 == 0) bad = 1 }
        END { for (q in n) if (n[q] != 5) bad = 1; printf "  %s: %d queries ranked%s\n", m, length(n), bad ? ", INCOMPLETE" : ""; exit bad }' \
        "$OUT/rank.$method.tsv" || status=1
      continue
    fi
  else
    measure "index.$method" "$BUILD/bin/vpr-index" -q -t "$THREADS" -m "$method" "$OUT/db.vprs" -o "$OUT/db.$method.vpri"
    echo "  index file: $(($(stat -c %s "$OUT/db.$method.vpri") / 1000000)) MB"
    measure "query.$method" "$BUILD/bin/vpr-query" -t "$THREADS" -i "$OUT/db.$method.vpri" "$OUT/queries.vprs" \
      -k 5 -o "$OUT/rank.$method.tsv" 2>"$OUT/query.$method.log"
    sed -n 's/^vpr-query: /  /p' "$OUT/query.$method.log"
  fi
  # Query q/NNNN must rank db/<planted(q)> first, with every descriptor matched by the exact bf and
  # mih and at least half by the approximate methods (hbst finds about 0.7 of them).
  if ! awk -F'\t' -v images="$IMAGES" -v queries="$QUERIES" -v per="$PER_IMAGE" -v m="$method" \
      -v least="$(case "$method" in bf | mih*) echo 1 ;; *) echo 0.5 ;; esac)" '
      /^#/ { next }
      $2 == 0 {
        q = substr($1, 3) + 0; want = sprintf("db/%07d", int(q * images / queries) + q % 7); seen[q] = 1
        if ($3 != want || $5 < least * per) { printf "  %s: %s ranks %s first (%s matches), want %s\n", m, $1, $3, $5, want; bad = 1 }
      }
      END {
        for (q = 0; q < queries; ++q) if (!(q in seen)) { printf "  %s: q/%04d has no ranking\n", m, q; bad = 1 }
        if (!bad) printf "  %s: all %d planted images ranked first\n", m, queries
        exit bad
      }' "$OUT/rank.$method.tsv"; then
    status=1
  fi
  [ -n "$KEEP" ] || rm -f "$OUT/db.$method.vpri"
done
exit $status
