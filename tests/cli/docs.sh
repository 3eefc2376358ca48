#!/usr/bin/env bash
# Every tool's page in docs/ lists exactly the options its --help shows.
. "$(dirname "$0")/lib.sh"

case_help_matches_docs() {
  local tool page n=0
  for tool in "$VPR_BIN"/vpr-*; do
    [ -x "$tool" ] || continue
    n=$((n + 1))
    page="$VPR_SRC/docs/$(basename "$tool").md"
    [ -f "$page" ] || fail "$(basename "$tool") has no page $page"
    "$tool" --help >"$WORK/help" || fail "$(basename "$tool") --help failed"
    grep -oE -- '--[a-z][a-z0-9-]+' "$WORK/help" | sort -u >"$WORK/help.opts"
    sed -n '/^## OPTIONS/,/^## /p' "$page" | grep -oE -- '--[a-z][a-z0-9-]+' | sort -u >"$WORK/doc.opts"
    diff -u "$WORK/help.opts" "$WORK/doc.opts" >"$WORK/diff" ||
      fail "$(basename "$tool"): --help and $page differ in options:
$(cat "$WORK/diff")"
  done
  [ "$n" -ge 1 ] || fail "no tools found in $VPR_BIN"
}

# The learners (built into learn/ beside bin/) share one page, docs/vpr-learn.md: the options of
# their --help outputs together are the options that page lists.
case_learners_match_docs() {
  local tool n=0 page="$VPR_SRC/docs/vpr-learn.md"
  : >"$WORK/help.all"
  for tool in "$VPR_BIN"/../learn/vpr-learn-*; do
    [ -x "$tool" ] || continue
    n=$((n + 1))
    "$tool" --help >"$WORK/help" || fail "$(basename "$tool") --help failed"
    grep -oE -- '--[a-z][a-z0-9-]+' "$WORK/help" >>"$WORK/help.all"
  done
  [ "$n" -eq 3 ] || fail "expected the three learners in $VPR_BIN/../learn, found $n"
  sort -u "$WORK/help.all" >"$WORK/help.opts"
  sed -n '/^## OPTIONS/,/^## /p' "$page" | grep -oE -- '--[a-z][a-z0-9-]+' | sort -u >"$WORK/doc.opts"
  diff -u "$WORK/help.opts" "$WORK/doc.opts" >"$WORK/diff" ||
    fail "the learners' --help and $page differ in options:
$(cat "$WORK/diff")"
}

run_case "$@"
