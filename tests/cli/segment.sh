#!/usr/bin/env bash
# CLI tests of vpr-segment (docs/vpr-segment.md): the built-in labeller, an ONNX model that the test
# writes itself with python3-onnx (run through OpenCV's dnn module), and the maps fed to vpr-augment.
. "$(dirname "$0")/lib.sh"
PY=/usr/bin/python3
CORRIDOR="$VPR_SRC/tests/data/corridor"

# The first N corridor queries listed relative to $WORK/ds (names "query/0000000.jpg", ...).
corridor_list() {
  local n=$1
  mkdir -p "$WORK/ds"
  ln -sfn "$CORRIDOR/query" "$WORK/ds/query"
  ls "$CORRIDOR/query" | head -n "$n" | sed 's|^|query/|' >"$WORK/ds/list$n.txt"
  echo "$WORK/ds/list$n.txt"
}

# A PNG reader (8-bit grey, no interlace: what vpr-segment writes) and an RGB PNG writer, in Python.
cat >"$WORK/png.py" <<'PY'
import struct, zlib
def chunk(tag, data):
    return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)
def write_rgb(path, w, h, pixel):
    rows = b"".join(b"\0" + b"".join(bytes(pixel(x, y)) for x in range(w)) for y in range(h))
    open(path, "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
                           chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))
def read_grey(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    at, idat = 8, b""
    while at < len(data):
        n, tag = struct.unpack(">I4s", data[at:at + 8])
        body = data[at + 8:at + 8 + n]
        if tag == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert (depth, ctype, interlace) == (8, 0, 0), (path, depth, ctype, interlace)
        elif tag == b"IDAT":
            idat += body
        at += 12 + n
    raw, rows, prev = zlib.decompress(idat), [], bytearray(w)
    for y in range(h):
        f, line = raw[y * (w + 1)], bytearray(raw[y * (w + 1) + 1:(y + 1) * (w + 1)])
        for x in range(w):
            a, b, c = (line[x - 1] if x else 0), prev[x], (prev[x - 1] if x else 0)
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
            else: assert f == 0, f
        rows.append(list(line))
        prev = line
    return w, h, rows
PY

# A 24 x 12 image: columns 0-7 red, 8-15 green, 16-23 blue.
stripes_image() {
  "$PY" - "$WORK/stripes.png" <<'PY' || fail "stripes image"
import sys; sys.path.insert(0, sys.argv[1].rsplit("/", 1)[0]); import png
png.write_rgb(sys.argv[1], 24, 12, lambda x, y: [(255, 0, 0), (0, 255, 0), (0, 0, 255)][x // 8])
PY
}

# A 1x1 convolution, 3 input channels -> 3 class scores: class 0 = channel 2 (R of OpenCV's BGR
# input), class 1 = channel 1 (G), class 2 = channel 0 (B); input 1 x 3 x H x W of any size.
write_model() {
  "$PY" - "$WORK/conv.onnx" <<'PY' || fail "python3-onnx is needed (apt-get install python3-onnx)"
import sys
import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
w = np.zeros((3, 3, 1, 1), dtype=np.float32)
w[0, 2, 0, 0] = w[1, 1, 0, 0] = w[2, 0, 0, 0] = 1.0
graph = helper.make_graph(
    [helper.make_node("Conv", ["x", "w"], ["scores"], kernel_shape=[1, 1])], "conv1x1",
    [helper.make_tensor_value_info("x", TensorProto.FLOAT, [1, 3, "H", "W"])],
    [helper.make_tensor_value_info("scores", TensorProto.FLOAT, [1, 3, "H", "W"])],
    [numpy_helper.from_array(w, "w")])
model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 11)])
model.ir_version = 7
onnx.checker.check_model(model)
onnx.save(model, sys.argv[1])
PY
}

case_help() {
  run vpr-segment --help
  expect_status 0
  for opt in --list --output --model --input-size --mean --scale --swap-rb --classes --class-names \
    --skip-unreadable --threads; do
    expect_out_contains "$opt"
  done
}

case_bad_usage() {
  local img="$CORRIDOR/query/0000000.jpg"
  run vpr-segment "$img"
  expect_status 2
  expect_err_contains "vpr-segment: error:"
  expect_err_contains "--output is required"
  run vpr-segment -o "$WORK/l"
  expect_status 2
  expect_err_contains "no images given"
  run vpr-segment --mean 1,2,3 -o "$WORK/l" "$img"
  expect_status 2
  expect_err_contains "--mean and --scale need --model"
  run vpr-segment --classes 1 -o "$WORK/l" "$img"
  expect_status 2
  expect_err_contains "2..256 classes"
  run vpr-segment --list "$WORK/nope.txt" -o "$WORK/l"
  expect_status 2
  expect_err_contains "$WORK/nope.txt: no such image list"
  run vpr-segment -o "$WORK/l" ../x.jpg
  expect_status 2
  expect_err_contains "outside"
  run vpr-segment -o "$WORK/l" a/x.jpg a/x.png
  expect_status 2
  expect_err_contains "would both get the map $WORK/l/a/x.png"
  [ ! -e "$WORK/l" ] || fail "a usage error left output"
}

case_unreadable() {
  printf 'this is not an image' >"$WORK/text.png"
  run vpr-segment -o "$WORK/l" "$WORK/text.png"
  expect_status 1
  expect_err_contains "$WORK/text.png: not a readable image"
  run vpr-segment -o "$WORK/l" "$WORK/missing.png"
  expect_status 1
  expect_err_contains "$WORK/missing.png: cannot open"
  run vpr-segment --skip-unreadable -o "$WORK/l" "$WORK/text.png" "$CORRIDOR/query/0000001.jpg"
  expect_status 0
  expect_err_contains "warning: skipping $WORK/text.png: not a readable image"
  [ -f "$WORK/l/$CORRIDOR/query/0000001.png" ] || fail "no map for the readable image"
  "$PY" - "$WORK/l/classes.json" "$WORK/text.png" <<'PY' || fail "classes.json: $(cat "$WORK/l/classes.json")"
import json, sys
c = json.load(open(sys.argv[1]))
assert c["images"] == 1 and c["skipped"][0]["name"] == sys.argv[2], c
PY
}

# A run that fails leaves none of its outputs: no empty folder when the only image is
# unreadable, no maps of the images before an unreadable one, and a folder that was there before
# keeps what it held.
case_no_leftovers() {
  printf 'this is not an image' >"$WORK/text.png"
  run vpr-segment -o "$WORK/new/labels" "$WORK/text.png"
  expect_status 1
  [ ! -e "$WORK/new" ] || fail "the failed run left a folder: $(find "$WORK/new")"
  run vpr-segment -o "$WORK/l" "$CORRIDOR/query/0000001.jpg" "$CORRIDOR/query/0000002.jpg" "$WORK/text.png"
  expect_status 1
  expect_err_contains "$WORK/text.png: not a readable image"
  [ ! -e "$WORK/l" ] || fail "the failed run left maps: $(find "$WORK/l")"
  mkdir -p "$WORK/keep"
  printf 'mine\n' >"$WORK/keep/notes.txt"
  run vpr-segment -o "$WORK/keep" "$CORRIDOR/query/0000001.jpg" "$WORK/text.png"
  expect_status 1
  [ "$(find "$WORK/keep" | sort)" = "$(printf '%s\n' "$WORK/keep" "$WORK/keep/notes.txt")" ] ||
    fail "the failed run changed the folder: $(find "$WORK/keep")"
  run vpr-segment -o "$WORK/keep" "$CORRIDOR/query/0000001.jpg"
  expect_status 0
  [ -f "$WORK/keep/$CORRIDOR/query/0000001.png" ] && [ -f "$WORK/keep/classes.json" ] || fail "no map or classes.json"
}

case_builtin_maps() {
  local list
  list=$(corridor_list 6)
  run vpr-segment -t 1 --list "$list" -o "$WORK/a"
  expect_status 0
  expect_err_contains "6 label maps (built-in labeller, 12 classes)"
  expect_err_contains "use them with: vpr-augment --cue 'label:12,map=$WORK/a/{dir}/{stem}.png'"
  "$PY" - "$WORK" "$WORK/a" <<'PY' || fail "maps"
import json, os, sys
sys.path.insert(0, sys.argv[1]); import png
c = json.load(open(os.path.join(sys.argv[2], "classes.json")))
assert c["classes"] == 12 and len(c["names"]) == 12 and c["labeller"] == "builtin", c
assert c["parameters"]["grey_levels"] == 3 and c["parameters"]["hue_sectors"] == 3, c
assert c["pattern"] == sys.argv[2] + "/{dir}/{stem}.png", c
assert c["images"] == 6 and c["history"][0]["program"] == "vpr-segment", c
seen = set()
for i in range(6):
    w, h, rows = png.read_grey(os.path.join(sys.argv[2], "query", "%07d.png" % i))
    assert (w, h) == (160, 120)
    for r in rows: seen.update(r)
assert max(seen) < 12 and len(seen) >= 4, seen
PY
  # Any thread count, the same bytes.
  run vpr-segment -t 2 --no-history --list "$list" -o "$WORK/b"
  expect_status 0
  mv "$WORK/b" "$WORK/c"
  run vpr-segment -t 1 --no-history --list "$list" -o "$WORK/b"
  expect_status 0
  diff -r "$WORK/b" "$WORK/c" >/dev/null || fail "output depends on the thread count"
  for i in 0 1 2 3 4 5; do
    cmp -s "$WORK/a/query/000000$i.png" "$WORK/b/query/000000$i.png" || fail "map $i differs between runs"
  done
  ! grep -q history "$WORK/b/classes.json" || fail "--no-history"
}

case_onnx_model() {
  write_model
  stripes_image
  run vpr-segment --model "$WORK/conv.onnx" --classes 3 --scale 0.00392156862745098 -o "$WORK/m" "$WORK/stripes.png"
  expect_status 0
  expect_err_contains "1 label maps (ONNX model, 3 classes)"
  printf 'red\n# comment\n\ngreen\nblue\n' >"$WORK/names.txt"
  run vpr-segment --model "$WORK/conv.onnx" --classes 3 --swap-rb --input-size 12x6 --class-names "$WORK/names.txt" \
    -o "$WORK/s" "$WORK/stripes.png"
  expect_status 0
  "$PY" - "$WORK" <<'PY' || fail "model labels"
import json, sys
sys.path.insert(0, sys.argv[1]); import png
w, h, rows = png.read_grey(sys.argv[1] + "/m" + sys.argv[1] + "/stripes.png")
assert (w, h) == (24, 12), (w, h)
assert all(r == [0] * 8 + [1] * 8 + [2] * 8 for r in rows), rows
# RGB fed: class 0 (channel 2) is now blue; computed at 12 x 6 and resized back by nearest neighbour.
w, h, rows = png.read_grey(sys.argv[1] + "/s" + sys.argv[1] + "/stripes.png")
assert (w, h) == (24, 12), (w, h)
assert all(r == [2] * 8 + [1] * 8 + [0] * 8 for r in rows), rows
c = json.load(open(sys.argv[1] + "/s/classes.json"))
assert c["names"] == ["red", "green", "blue"] and c["labeller"] == "onnx", c
p = c["parameters"]
assert p["swap_rb"] is True and p["input_size"] == [12, 6] and p["classes"] == 3, p
PY
  # Errors: a class count that is not the model's, a missing model, too few class names.
  run vpr-segment --model "$WORK/conv.onnx" --classes 4 -o "$WORK/x" "$WORK/stripes.png"
  expect_status 1
  expect_err_contains "$WORK/conv.onnx: the model's output has 3 class channels, --classes is 4"
  run vpr-segment --model "$WORK/none.onnx" --classes 3 -o "$WORK/x" "$WORK/stripes.png"
  expect_status 1
  expect_err_contains "$WORK/none.onnx: cannot open model"
  run vpr-segment --model "$WORK/stripes.png" --classes 3 -o "$WORK/x" "$WORK/stripes.png"
  expect_status 1
  expect_err_contains "not a readable ONNX model"
  run vpr-segment --model "$WORK/conv.onnx" --classes 4 --class-names "$WORK/names.txt" -o "$WORK/x" "$WORK/stripes.png"
  expect_status 2
  expect_err_contains "3 names for 4 classes"
  printf 'red\n\xff\xfe\nblue\n' >"$WORK/bad_names.txt"
  run vpr-segment --model "$WORK/conv.onnx" --classes 3 --class-names "$WORK/bad_names.txt" -o "$WORK/x" "$WORK/stripes.png"
  expect_status 1
  expect_err_contains "$WORK/bad_names.txt: line 2: class name '\\xFF\\xFE' is not valid UTF-8"
  printf 'red\ngr\teen\nblue\n' >"$WORK/bad_names.txt"
  run vpr-segment --model "$WORK/conv.onnx" --classes 3 --class-names "$WORK/bad_names.txt" -o "$WORK/x" "$WORK/stripes.png"
  expect_status 1
  expect_err_contains "$WORK/bad_names.txt: line 2: class name"
  run vpr-segment --model "$WORK/conv.onnx" --classes 3 --input-size 12 -o "$WORK/x" "$WORK/stripes.png"
  expect_status 2
  expect_err_contains "expected WxH"
  [ ! -e "$WORK/x/classes.json" ] || fail "a failed run wrote classes.json"
}

case_corridor_augment() {
  local list
  list=$(corridor_list 8)
  (cd "$WORK/ds" && vpr-extract -q --list "list8.txt" -o "$WORK/q.vprs") || fail "extract"
  run vpr-segment -q --list "$list" -o "$WORK/labels"
  expect_status 0
  (cd "$WORK/ds" && vpr-augment -q --cue "label:12,map=$WORK/labels/{dir}/{stem}.png" --weight 4 "$WORK/q.vprs" \
    -o "$WORK/sl.vprs") || fail "augment"
  run vpr-inspect --summary "$WORK/sl.vprs"
  expect_status 0
  expect_out_contains "descriptor:          orb, 304 bits stored (256 base), 304 augmented"
  expect_out_contains "label:12,map=$WORK/labels/{dir}/{stem}.png,weight=4: 12 bits, weight 4, append at bit 256"
  expect_out_contains "images:              8"
}

# A damaged image gives no label map: exit 1 naming it, or skipped with --skip-unreadable.
case_damaged_images() {
  local jpg="$CORRIDOR/query/0000002.jpg" size
  size=$(stat -c %s "$jpg")
  mkdir -p "$WORK/in"
  head -c $((size / 2)) "$jpg" >"$WORK/in/cut.jpg"
  run vpr-segment -o "$WORK/l" "$WORK/in/cut.jpg"
  expect_status 1
  expect_err_contains "vpr-segment: error: $WORK/in/cut.jpg: damaged JPEG image: truncated"
  grep -q "Premature end" "$WORK/stderr" && fail "libjpeg printed on stderr: $err"
  [ ! -e "$WORK/l" ] || fail "a run that wrote no map left its output folder"
  run vpr-segment --skip-unreadable -o "$WORK/l" "$WORK/in/cut.jpg"
  expect_status 1
  [ ! -e "$WORK/l" ] || fail "a run whose only image is unreadable left its output folder"
  mkdir -p "$WORK/mine"
  run vpr-segment -o "$WORK/mine" "$WORK/in/cut.jpg"
  expect_status 1
  [ -d "$WORK/mine" ] || fail "a folder that existed before the run was removed"
  run vpr-segment --skip-unreadable -o "$WORK/m" "$WORK/in/cut.jpg" "$jpg"
  expect_status 0
  expect_err_contains "warning: skipping $WORK/in/cut.jpg: damaged JPEG image"
  [ ! -e "$WORK/m/$WORK/in/cut.png" ] || fail "a label map was written from a damaged image"
  [ -f "$WORK/m/$CORRIDOR/query/0000002.png" ] || fail "no map for the readable image"
  run vpr-segment --max-pixels 100 -o "$WORK/n" "$jpg"
  expect_status 1
  expect_err_contains "is more than the cap of 100 pixels (--max-pixels)"
}

run_case "$@"
