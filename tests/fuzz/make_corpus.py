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


def binary_vocabulary(k, levels, parents, weights, rows, layout="orb 256 bits = 256 stored bits"):
    """parents: parent of nodes 1..M-1; rows: 4 u64 words per node 1..M-1."""
    m = len(parents) + 1
    parent = [0xFFFFFFFF] + parents
    count = [sum(1 for p in parent[1:] if p == i) for i in range(m)]
    body = b"\x89VPRVOC\n" + struct.pack("<HHIIBBHII", 1, 0, k, levels, 0, 0, 0, 4, len(layout)) + layout.encode()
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


def main():
    ones = [0xFFFFFFFFFFFFFFFF] * 4
    write("vocabulary", "two-words.bin", binary_vocabulary(2, 1, [0, 0], [0.5, 1.0], [[0] * 4, ones]))
    write("vocabulary", "two-levels.bin",
          binary_vocabulary(2, 2, [0, 0, 1, 1], [0.0, 0.7, 0.1, 0.2], [[1, 0, 0, 0], ones, [3, 0, 0, 0], [5, 0, 0, 0]]))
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


if __name__ == "__main__":
    main()
