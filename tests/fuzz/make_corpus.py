#!/usr/bin/env python3
"""Writes the small generated seed corpora of tests/fuzz/corpus/<target>/ (README.md).

The descriptor-set and index targets take their seeds from formats/examples/; the others start
from these few valid inputs, written from the format specs:
  vocabulary    formats/vocabulary.md sec. 2 (binary) and sec. 3 (ORB-SLAM text), 256-bit ORB
  ranking       formats/ranking.md
  ground_truth  formats/ground-truth.md sec. 2
  native_ground_truth  formats/ground-truth.md sec. 3 (the datasets' own files)
  image_list    docs/vpr-extract.md (image lists) and formats/cues.md (cue tables)
  cue_spec      formats/cues.md sec. 2
  method_spec   lib/vpr/search/registry.cpp (docs/vpr-index.md)
  json          formats/README.md, "JSON": documents at and past the nesting limit, brackets in strings
  (and deep-nesting seeds for ranking, stream, hdf5 and index: a value nested to the limit and past it)
  image         lib/vpr/image/image.hpp: a mode byte (0 gray, 1 color, 2 unchanged), then a small
                file of each format with a header parser (PNG, PNM, BMP, TIFF written here; the
                JPEG a copy of tests/data/corridor/query/0000000.jpg; WebP a header only)

Run from anywhere: python3 tests/fuzz/make_corpus.py
"""
import os
import struct
import zlib

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus")


def write(target, name, data):
    folder = os.path.join(HERE, target)
    os.makedirs(folder, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data)


def binary_vocabulary(k, levels, parents, weights, rows, layout="orb 256 bits = 256 stored bits", trained_on=None):
    """parents: parent of nodes 1..M-1; rows: 4 u64 words per node 1..M-1. Version 1.0 without
    trained_on, 2.0 (the trained-on count after the layout) with it."""
    m = len(parents) + 1
    parent = [0xFFFFFFFF] + parents
    count = [sum(1 for p in parent[1:] if p == i) for i in range(m)]
    major = 1 if trained_on is None else 2
    body = b"\x89VPRVOC\n" + struct.pack("<HHIIBBHII", major, 0, k, levels, 0, 0, 0, 4, len(layout)) + layout.encode()
    if trained_on is not None:
        body += struct.pack("<Q", trained_on)
    body += struct.pack("<Q", m)
    body += struct.pack("<%dI" % m, *parent) + struct.pack("<%dI" % m, *count)
    body += struct.pack("<%dd" % m, *([0.0] + weights))
    body += struct.pack("<%dQ" % (4 * m), *([0, 0, 0, 0] + [w for r in rows for w in r]))
    return body + struct.pack("<I", zlib.crc32(body))


def text_vocabulary(k, levels, nodes):
    lines = ["%d %d 0 0" % (k, levels)]
    for parent, leaf, data, weight in nodes:
        lines.append("%d %d %s %s" % (parent, leaf, " ".join(str(b) for b in data), repr(weight)))
    return "\n".join(lines) + "\n"


def png(width, height, colour_type, depth, rows):
    """A PNG of the given IHDR whose IDAT holds `rows` (bytes per row, filter 0 prepended)."""
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    raw = b"".join(b"\x00" + r for r in rows)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, depth, colour_type, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def bmp24(width, height, pixel):
    """A bottom-up 24-bit BMP (BITMAPINFOHEADER) with pixel(x, y) -> (b, g, r)."""
    stride = (3 * width + 3) // 4 * 4
    data = b"".join(bytes(sum((list(pixel(x, y)) for x in range(width)), [])).ljust(stride, b"\x00")
                    for y in reversed(range(height)))
    return (b"BM" + struct.pack("<IHHI", 54 + len(data), 0, 0, 54)
            + struct.pack("<IiiHHIIiiII", 40, width, height, 1, 24, 0, len(data), 2835, 2835, 0, 0) + data)


def tiff_gray(width, height, pixels):
    """A little-endian uncompressed 8-bit grey TIFF, one strip."""
    entries = [(256, 3, width), (257, 3, height), (258, 3, 8), (259, 3, 1), (262, 3, 1),
               (273, 4, None), (277, 3, 1), (278, 3, height), (279, 4, len(pixels))]
    offset = 8 + 2 + 12 * len(entries) + 4
    ifd = struct.pack("<H", len(entries))
    for tag, kind, value in entries:
        value = offset if value is None else value
        ifd += struct.pack("<HHI", tag, kind, 1) + (struct.pack("<HH", value, 0) if kind == 3 else struct.pack("<I", value))
    return b"II*\x00" + struct.pack("<I", 8) + ifd + struct.pack("<I", 0) + pixels


EXAMPLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "formats", "examples")
LIMIT = 128  # formats/README.md, "JSON"


def nested(depth, inner=""):
    return "[" * depth + inner + "]" * depth


def with_deep_extractor(data, depth, trailer_bytes, crc_at):
    """A stream or index file (preamble, header JSON, ..., trailer with a CRC-32 of all before it) whose
    header's extractor object holds a value of `depth` levels; the header itself adds two."""
    length = struct.unpack_from("<I", data, 12)[0]
    header = data[16:16 + length]
    assert header.count(b'"extractor":{') == 1
    header = header.replace(b'"extractor":{', b'"extractor":{"deep":' + nested(depth - 2).encode() + b",")
    body = data[:12] + struct.pack("<I", len(header)) + header + data[16 + length:len(data) - trailer_bytes]
    trailer = data[len(data) - trailer_bytes:]
    return body + trailer[:crc_at] + struct.pack("<I", zlib.crc32(body))


def deep_seeds():
    with open(os.path.join(EXAMPLES, "valid", "orb256.vprs"), "rb") as f:
        stream = f.read()
    with open(os.path.join(EXAMPLES, "index", "valid", "bf-tiny.vpri"), "rb") as f:
        index = f.read()
    for depth in (LIMIT, LIMIT + 1):
        write("stream", "header-depth-%d.vprs" % depth, with_deep_extractor(stream, depth, 24, 20))
        write("index", "header-depth-%d.vpri" % depth, with_deep_extractor(index, depth, 16, 12))
        # The metadata object holds the rest.
        write("ranking", "metadata-depth-%d.tsv" % depth,
              '#! {"descriptor": "orb", "deep": ' + nested(depth - 1) + "}\n# query\trank\treference\tscore\nq\t0\tr\t1\n")
    write("json", "header.json", '{"descriptor": {"type": "orb", "bits": 256}, "cues": [], "history": '
                                 '[{"program": "vpr-extract", "argv": ["a", "[b]"], "details": {"x": [1, 2.5e3, null]}}]}')
    write("json", "depth-%d.json" % LIMIT, nested(LIMIT, "0"))
    write("json", "depth-%d.json" % (LIMIT + 1), nested(LIMIT + 1))
    write("json", "objects-depth-%d.json" % (LIMIT + 1), '{"k":' * (LIMIT + 1) + "1" + "}" * (LIMIT + 1))
    write("json", "brackets-in-strings.json",
          nested(LIMIT - 1, '"\\"' + "[{" * 300 + '\\\\", "]]]}}}", "\\u005b"'))
    write("json", "unclosed-60000.json", "[" * 60000)
    write("json", "mixed-invalid.json", '[{"a": [1, 2}, "b" ]')
    write("json", "two-documents.json", '[1] [2]')
    write("ranking", "metadata-depth-20000.tsv",
          '#! {"deep": ' + nested(20000) + "}\n# query\trank\treference\tscore\nq\t0\tr\t1\n")
    try:
        import h5py
        import numpy as np
    except ImportError:
        print("make_corpus.py: h5py not found; the hdf5 seeds are not rewritten")
        return
    for depth in (LIMIT, LIMIT + 1):
        folder = os.path.join(HERE, "hdf5")
        os.makedirs(folder, exist_ok=True)
        with h5py.File(os.path.join(EXAMPLES, "valid", "orb256.h5"), "r") as f, \
                h5py.File(os.path.join(folder, "header-depth-%d.h5" % depth), "w", track_order=False) as g:
            for name in f:
                f.copy(f[name], g, name)
            for key, value in f.attrs.items():
                g.attrs[key] = value
            header = bytes(f.attrs["header"])
            g.attrs["header"] = np.bytes_(header.replace(b'"extractor":{',
                                                         b'"extractor":{"deep":' + nested(depth - 2).encode() + b","))


def main():
    deep_seeds()
    ones = [0xFFFFFFFFFFFFFFFF] * 4
    write("vocabulary", "two-words.bin", binary_vocabulary(2, 1, [0, 0], [0.5, 1.0], [[0] * 4, ones]))
    write("vocabulary", "two-levels.bin",
          binary_vocabulary(2, 2, [0, 0, 1, 1], [0.0, 0.7, 0.1, 0.2], [[1, 0, 0, 0], ones, [3, 0, 0, 0], [5, 0, 0, 0]]))
    write("vocabulary", "two-words-2.0.bin",
          binary_vocabulary(2, 1, [0, 0], [0.5, 1.0], [[0] * 4, ones], trained_on=1000))
    write("vocabulary", "two-words.txt", text_vocabulary(2, 1, [(0, 1, [0] * 32, 0.5), (0, 1, [255] * 32, 1.0)]))
    write("vocabulary", "two-levels.txt",
          text_vocabulary(3, 2, [(0, 0, [1] * 32, 0), (0, 1, [200] * 32, 0.25), (1, 1, [7] * 32, 1.5), (1, 1, [9] * 32, 2)]))

    header = "# query\trank\treference\tscore\tmatches\tseconds\n"
    write("ranking", "basic.tsv",
          '#! {"descriptor": "orb", "method": "bf", "lambda": 16}\n' + header +
          "q/0.jpg\t0\tr/0.jpg\t312\t312\t0.021\nq/0.jpg\t1\tr/1.jpg\t250\t250\t0.021\nq/1.jpg\t0\t-\t\t\t0.019\n")
    write("ranking", "gaps-extra-columns.tsv",
          "# comment\n# query\trank\treference\tscore\tmatches\tseconds\textra\r\n"
          "a\t3\tb\t-1.5e3\t0\t1e-3\tx\na\t1\tc\t0.1\t7\t0\ty\n\nb\t0\ta\t2\t1\t0.5\tz\n")

    write("ground_truth", "labels.tsv", "# query\treference\tlabel\nq1\tr1\tgood\nq1\tr2\tok\nq1\tr3\tjunk\nq2\tr1\nq3\n")
    write("ground_truth", "crlf.tsv", "a\tb\tgood\r\nc\r\n\r\n# end\r\n")

    # native_ground_truth: the first byte picks the form (0 pairs, 1 groups, 2 holidays, 3 zubud, 4 kitti-poses).
    write("native_ground_truth", "pairs.txt", "\x00# query relevant...\nq0 r0 r1\nq1\n\nq2 r2\n")
    write("native_ground_truth", "groups.txt", "\x01a.jpg 0\nb.jpg 0\nc.jpg 1\n")
    write("native_ground_truth", "holidays.dat", "\x02100000.jpg 0 100001.jpg 1 100002.jpg\n100100.jpg 0 100101.jpg\n")
    write("native_ground_truth", "zubud.txt", "\x03Query Object\nqimg0001.JPG object0001\nqimg0002.JPG object0002.view03.png\n")
    pose = lambda x: "1 0 0 %g 0 1 0 0 0 0 1 0" % x
    write("native_ground_truth", "kitti.txt", "\x04" + "".join(pose(x) + "\n" for x in [0, 1, 2, 30, 0.5, 1.5]))
    # image_list: the first byte picks the reader (even: image list, odd: cue table with column v).
    write("image_list", "list.txt", "\x00# images\nquery/0000000.jpg\n  /abs/b.png  \n\ncaf\u00e9.jpg # comment\n")
    write("image_list", "table.tsv", "\x01image\tv\tw\na.jpg\t1.5\tx\nb.jpg\t-2e3\ty\n")
    write("image_list", "table.csv", "\x01# image,v\r\n\"a,b.jpg\",1\r\nc.jpg, 2 \r\n")

    for i, spec in enumerate(["kc:9x9", "kc:3x3,name=coarse,weight=8", "kc:9x9,weight=16,mode=weighted",
                              "label:12,map=labels/{dir}/{stem}.png",
                              "depth:8,map=depth/{stem}.png,min=0.5,max=20,scale=0.001,weight=2",
                              "column:east+north,table=gps.tsv,intervals=20,min=-1000,max=1000,weight=8,mode=weighted",
                              "label:4,values=label,mode=append"]):
        write("cue_spec", "spec-%d.txt" % i, spec)

    for i, spec in enumerate(["bf", "hbst:leaf=50,delta=0.1", "hbst:delta=0.5,leaf=2", "lsh:tables=10,key=20,probe=2,seed=0",
                              "bow:k=10,levels=6,weighting=tfidf,scoring=l1,direct=-1,seed=0", "bow:vocabulary=db.voc"]):
        write("method_spec", "spec-%d.txt" % i, spec)

    gray = [bytes((x * 30 + y * 7) % 256 for x in range(8)) for y in range(6)]
    write("image", "gray8.png", b"\x00" + png(8, 6, 0, 8, gray))
    write("image", "rgb8.png", b"\x01" + png(4, 3, 2, 8, [bytes(range(y * 12, y * 12 + 12)) for y in range(3)]))
    write("image", "gray16.png", b"\x02" + png(3, 2, 0, 16, [struct.pack(">3H", 0, 1000, 65535), struct.pack(">3H", 7, 8, 9)]))
    write("image", "rgba8.png", b"\x02" + png(2, 2, 6, 8, [bytes(range(8)), bytes(range(8, 16))]))
    write("image", "p5.pgm", b"\x00P5\n# comment\n3 2\n255\n" + bytes([1, 2, 3, 4, 5, 6]))
    write("image", "p2.pgm", b"\x01P2\n3 2\n9\n0 1 2\n3 4 9\n")
    write("image", "p6.ppm", b"\x01P6\n2 2\n255\n" + bytes(range(12)))
    write("image", "p1.pbm", b"\x02P1\n4 2\n0 1 0 1\n1 1 0 0\n")
    write("image", "bgr.bmp", b"\x01" + bmp24(3, 2, lambda x, y: (x * 80, y * 120, 200)))
    write("image", "gray.tif", b"\x00" + tiff_gray(4, 3, bytes(range(0, 240, 20))))
    jpeg = os.path.join(os.path.dirname(HERE), "..", "data", "corridor", "query", "0000000.jpg")
    with open(jpeg, "rb") as f:
        write("image", "corridor.jpg", b"\x00" + f.read())
    vp8l = b"RIFF" + struct.pack("<I", 22) + b"WEBPVP8L" + struct.pack("<I", 10) + b"\x2f" + struct.pack("<I", 639 | 479 << 14)
    write("image", "header-only.webp", b"\x00" + vp8l.ljust(32, b"\x00"))


if __name__ == "__main__":
    main()
