#!/usr/bin/env bash
# The paper's experiment rules of Makefile.examples (docs/experiments.md) on a small sweep of the
# bundled Corridor images: they run, are resumable, and reproduce the cue's effect.
. "$(dirname "$0")/lib.sh"
PY=${VPR_PYTHON:-python3}
[ -n "$PY" ] || PY=python3

paper() {
  make -s -C "$VPR_SRC" -f Makefile.examples BUILD_DIR="$(dirname "$VPR_BIN")" DATASET=corridor LAMBDAS="0 16" \
    METHODS="bf hbst" OUT="$WORK/paper" "$@"
}

case_paper_rules_small() {
  paper -j2 paper >"$WORK/log" 2>&1 || fail "make paper failed: $(tail -20 "$WORK/log")"
  local f
  for f in table.md table.tsv metrics.orb.kc0.bf.json metrics.orb.kc16.hbst.json; do
    [ -s "$WORK/paper/$f" ] || fail "no $f"
  done
  ls "$WORK/paper"/fig-*.svg >/dev/null 2>&1 || fail "no figures"
  # Resumable: a second run rewrites nothing.
  touch "$WORK/marker"
  sleep 1.1
  paper -j2 paper >"$WORK/log2" 2>&1 || fail "second make paper failed: $(tail -20 "$WORK/log2")"
  [ -z "$(find "$WORK/paper" -newer "$WORK/marker" -type f)" ] ||
    fail "a second run rewrote: $(find "$WORK/paper" -newer "$WORK/marker" -type f)"
  "$PY" - "$WORK/paper" <<'PYEOF' || fail "the kc cue does not raise bf's mAP on Corridor"
import json, sys
m = lambda l: json.load(open(f"{sys.argv[1]}/metrics.orb.kc{l}.bf.json"))["rankings"][0]["map"]
assert m(16) > m(0) + 0.2, (m(0), m(16))
PYEOF
}

run_case "$@"
