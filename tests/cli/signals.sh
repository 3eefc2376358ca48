#!/usr/bin/env bash
# How outputs reach their names (docs/reliability.md, "Signals, temporaries and all or none"):
# signals at random points of a run (seeded): whatever the moment, a run's outputs are all there
# under their names or none of them, and no temporary file or folder of the run is left; and an
# output through a symbolic link writes the link's target, the link stays.
. "$(dirname "$0")/lib.sh"

TRIALS=20
# On a tmpfs where there is one: the 300 fsyncs of `--shards 300` take 1.7 s on this machine's ext4
# (loaded), 30 ms there, where `--shards 1500` takes 0.2 s. Either is far more than 64 outputs.
SHARDS=300
if [ -d /dev/shm ] && [ -w /dev/shm ]; then
  rm -rf "$WORK"
  WORK=$(mktemp -d /dev/shm/vpr-signals.XXXXXX)
  SHARDS=1500
fi
RANDOM=2026  # the same delays and signals on every run of the test

# make_set N FILE [K]: a text descriptor set of N images of K ORB descriptors each (default 2;
# seeded, with the ORB example's header).
make_set() {
  python3 - "$1" "$EXAMPLES/valid/orb256.jsonl" "$2" "${3:-2}" <<'PY' || fail "making a set of $1 images"
import random, sys
n, example, out, k = int(sys.argv[1]), sys.argv[2], sys.argv[3], int(sys.argv[4])
rng = random.Random(n)
with open(example) as f, open(out, "w") as o:
    o.write(f.readline())
    for i in range(n):
        kps = ",".join("[%d.5,%d.5,31.0,0.0,0.001,0]" % (rng.randrange(600), rng.randrange(440)) for _ in range(k))
        descs = ",".join('"%064x"' % rng.getrandbits(256) for _ in range(k))
        o.write('{"id":%d,"name":"img/%05d.png","width":640,"height":480,"keypoints":[%s],"descriptors":[%s]}\n'
                % (i, i, kps, descs))
    o.write('{"end":{"images":%d}}\n' % n)
PY
}

# A random delay in seconds, from 0 to 1.2 times MS milliseconds (past the end of a run too).
delay_seconds() {
  local ms=$((RANDOM % ($1 * 12 / 10 + 1)))
  printf '%d.%03d' $((ms / 1000)) $((ms % 1000))
}

# Milliseconds that CMD... takes (an undisturbed run; fails if the run does).
time_ms() {
  local t0 t1
  t0=$(date +%s%N)
  "$@" >/dev/null 2>"$WORK/stderr" </dev/null || return 1
  t1=$(date +%s%N)
  echo $(((t1 - t0) / 1000000 + 1))
}

# Starts CMD... in the background, sends a random one of SIGNALS after a random delay of up to 1.2
# times MS, and waits; leaves $signalled (the signal) and $status.
interrupt() {
  local ms=$1 signals=$2
  shift 2
  local -a sigs
  read -ra sigs <<<"$signals"
  signalled=${sigs[$((RANDOM % ${#sigs[@]}))]}
  local pause
  pause=$(delay_seconds "$ms")
  (ulimit -c 0 && exec "$@" >/dev/null 2>"$WORK/stderr" </dev/null) &
  local pid=$!
  sleep "$pause"
  kill -s "$signalled" "$pid" 2>/dev/null
  wait "$pid"
  status=$?
}

# No temporary file (.NAME.PID.HEX.tmp) anywhere under DIR.
expect_no_temporaries() {
  local left
  left=$(find "$1" -name '.*.tmp' | head -5)
  [ -z "$left" ] || fail "$2: temporaries left: $left"
}

# vpr-index --shards 1500 (300 without a tmpfs): all shard files or none, whenever SIGINT or SIGTERM
# comes (and SIGHUP, SIGQUIT; SIGSEGV and SIGABRT sent by kill, which take the crash handler's path).
case_index_shards() {
  make_set 3000 "$WORK/set.jsonl"
  vpr-inspect --from-text "$WORK/set.jsonl" -o "$WORK/set.vprs" || fail "converting the set"
  mkdir "$WORK/calibrate"
  local ms trial n all=0 none=0
  ms=$(time_ms vpr-index -q -m bf --shards "$SHARDS" "$WORK/set.vprs" -o "$WORK/calibrate/db") ||
    fail "an undisturbed run failed: $(cat "$WORK/stderr")"
  [ "$(find "$WORK/calibrate" -name "db-*-of-$SHARDS.vpri" | wc -l)" = "$SHARDS" ] ||
    fail "--shards $SHARDS did not write $SHARDS files"
  for trial in $(seq "$TRIALS"); do
    rm -rf "$WORK/out" && mkdir "$WORK/out"
    interrupt "$ms" "INT TERM INT TERM HUP QUIT SEGV ABRT" \
      vpr-index -q -m bf --shards "$SHARDS" "$WORK/set.vprs" -o "$WORK/out/db"
    n=$(find "$WORK/out" -name "db-*-of-$SHARDS.vpri" | wc -l)
    [ "$n" = 0 ] || [ "$n" = "$SHARDS" ] ||
      fail "trial $trial (SIG$signalled, exit $status): $n of the $SHARDS shards are under their names"
    expect_no_temporaries "$WORK/out" "trial $trial (SIG$signalled, exit $status)"
    [ "$n" = "$SHARDS" ] && all=$((all + 1)) || none=$((none + 1))
    [ "$n" = 0 ] && [ "$status" = 0 ] && fail "trial $trial: exit 0 without the shards"
  done
  echo "index_shards: $all runs with all shards, $none with none (a run takes $ms ms)"
  [ "$none" -gt 0 ] || fail "no signal came before the end of a run: the delays test nothing"
}

# vpr-segment: all maps and classes.json, or none of them and none of the folders it made.
case_segment() {
  python3 - "$WORK/img" <<'PY' || fail "making images"
import os, random, sys
rng = random.Random(7)
for i in range(120):
    d = os.path.join(sys.argv[1], "part%d" % (i % 6), "deep")
    os.makedirs(d, exist_ok=True)
    w, h = 48, 40
    with open(os.path.join(d, "%03d.ppm" % i), "wb") as f:
        f.write(b"P6 %d %d 255\n" % (w, h) + bytes(rng.randrange(256) for _ in range(w * h * 3)))
PY
  find "$WORK/img" -name '*.ppm' | sort >"$WORK/list.txt"
  local ms trial maps all=0 none=0
  ms=$(time_ms vpr-segment -q -t 1 --list "$WORK/list.txt" -o "$WORK/calibrate") ||
    fail "an undisturbed run failed: $(cat "$WORK/stderr")"
  local expected
  expected=$(find "$WORK/calibrate" -name '*.png' | wc -l)
  [ "$expected" = 120 ] || fail "vpr-segment wrote $expected maps, not 120"
  for trial in $(seq "$TRIALS"); do
    rm -rf "$WORK/out"
    interrupt "$ms" "INT TERM" vpr-segment -q -t 1 --list "$WORK/list.txt" -o "$WORK/out/maps"
    if [ -e "$WORK/out" ]; then
      maps=$(find "$WORK/out" -name '*.png' | wc -l)
      [ "$maps" = 120 ] && [ -f "$WORK/out/maps/classes.json" ] ||
        fail "trial $trial (SIG$signalled, exit $status): left $WORK/out with $maps maps: $(find "$WORK/out" | head -5)"
      expect_no_temporaries "$WORK/out" "trial $trial (SIG$signalled)"
      all=$((all + 1))
    else
      [ "$status" = 0 ] && fail "trial $trial: exit 0 without its maps"
      none=$((none + 1))
    fi
  done
  echo "segment: $all runs with all maps, $none with no folder (a run takes $ms ms)"
  [ "$none" -gt 0 ] || fail "no signal came before the end of a run: the delays test nothing"
}

# A tool with one output (vpr-inspect converting a set): the whole file under its name, or nothing.
case_single_output() {
  make_set 20000 "$WORK/set.jsonl"
  local ms trial all=0 none=0
  mkdir "$WORK/out"
  ms=$(time_ms vpr-inspect --no-history --from-text "$WORK/set.jsonl" -o "$WORK/out/full.vprs") ||
    fail "an undisturbed run failed: $(cat "$WORK/stderr")"
  for trial in $(seq "$TRIALS"); do
    rm -f "$WORK/out/set.vprs"
    interrupt "$ms" "INT TERM" vpr-inspect --no-history --from-text "$WORK/set.jsonl" -o "$WORK/out/set.vprs"
    if [ -e "$WORK/out/set.vprs" ]; then
      cmp -s "$WORK/out/set.vprs" "$WORK/out/full.vprs" || fail "trial $trial: an incomplete file under the name"
      all=$((all + 1))
    else
      none=$((none + 1))
    fi
    expect_no_temporaries "$WORK/out" "trial $trial (SIG$signalled)"
  done
  echo "single_output: $all complete, $none absent (a run takes $ms ms)"
  [ "$none" -gt 0 ] || fail "no signal came before the end of a run: the delays test nothing"
}

# Memory of `--shards N` grows with the shards' data, not with N: 1500 shards of 2 images (50
# descriptors each) take no more than 2 shards of 1500 (with each waiting shard's write buffer kept,
# 8.4 MiB more).
case_memory_per_output() {
  [ -x /usr/bin/time ] || { echo "memory_per_output: no /usr/bin/time, not measured"; return; }
  sanitized vpr-index && { echo "memory_per_output: a sanitizer build, not measured"; return; }
  make_set 3000 "$WORK/set.jsonl" 50
  mkdir "$WORK/two" "$WORK/many"
  /usr/bin/time -f %M -o "$WORK/two.kib" vpr-index -q -m bf --shards 2 "$WORK/set.jsonl" -o "$WORK/two/db" ||
    fail "--shards 2 failed"
  /usr/bin/time -f %M -o "$WORK/many.kib" vpr-index -q -m bf --shards 1500 "$WORK/set.jsonl" -o "$WORK/many/db" ||
    fail "--shards 1500 failed"
  local two many
  two=$(tail -1 "$WORK/two.kib")
  many=$(tail -1 "$WORK/many.kib")
  echo "memory_per_output: peak resident set $two KiB with 2 shards, $many KiB with 1500"
  [ "$many" -lt $((two + 5120)) ] || fail "--shards 1500 takes $many KiB, --shards 2 $two KiB: more than 5 MiB apart"
}

# -o through symbolic links whose targets do not exist yet: the targets are written, the links stay.
case_symlink_outputs() {
  mkdir -p "$WORK/real" "$WORK/links"
  ln -s ../real/one.vprs "$WORK/links/one.vprs"  # relative: from the link's folder
  ln -s "$WORK/links/one-more" "$WORK/links/chain.vprs"
  ln -s ../real/two.vprs "$WORK/links/one-more"
  local link
  for link in one chain; do
    (cd / && vpr-inspect --from-text "$EXAMPLES/valid/orb256.jsonl" -o "$WORK/links/$link.vprs") ||
      fail "writing through $link.vprs failed"
    [ -L "$WORK/links/$link.vprs" ] || fail "$link.vprs was replaced: $(ls -l "$WORK/links")"
  done
  vpr-inspect --check "$WORK/real/one.vprs" >/dev/null || fail "real/one.vprs is not the set"
  vpr-inspect --check "$WORK/real/two.vprs" >/dev/null || fail "real/two.vprs is not the set"
  [ "$(ls -A "$WORK/real" | tr '\n' ' ')" = "one.vprs two.vprs " ] || fail "real/ holds $(ls -A "$WORK/real")"
  # A dangling link into a folder that does not exist: an error naming the link, which stays.
  ln -s "$WORK/missing/x.vpri" "$WORK/links/nowhere.vpri"
  run vpr-index -q -m bf "$EXAMPLES/valid/orb256.jsonl" -o "$WORK/links/nowhere.vpri"
  expect_status 1
  expect_err_contains "nowhere.vpri: is a symbolic link to $WORK/missing/x.vpri, whose folder does not exist"
  [ -L "$WORK/links/nowhere.vpri" ] && [ ! -e "$WORK/missing" ] || fail "the dangling link changed"
}

run_case "$@"
