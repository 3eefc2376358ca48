#!/usr/bin/env python3
"""Writes formats/examples/index/valid/ and formats/examples/index/invalid/ from formats/index.md alone.

An independent writer of the index file format (formats/index.md) in plain Python (standard library
only), so the conformance test (tests/formats/test_index_conformance.cpp) checks the C++ reader
against a second implementation. It also computes, by brute force in Python, what queries against the
valid files must return (valid/EXPECTED.json). Deterministic: run it again and every file comes out
byte-identical.

    python3 formats/examples/make_index_examples.py      # writes next to this script

valid/EXPECTED.json: {"files": {name: {"version", "method", "spec", "layout", "history_programs",
"images": [{"id", "name", "width", "height", "descriptors"}], "descriptors", "queries": [{"score",
"threshold", "descriptors": [hex], "cue_bits": [hex], "counts": [per image position]}]}}}.
Hex strings are packed bit strings in file byte order (bit i in byte i/8 at position i%8).
invalid/EXPECTED.tsv: file, error kind (truncated|version|format), a substring of the message.
"""
import json
import os
import random
import struct
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "index")
VALID = os.path.join(ROOT, "valid")
INVALID = os.path.join(ROOT, "invalid")
MAGIC = b"\x89VPRIX\r\n"
END = b"END!"


# ---------------------------------------------------------------- bit strings (descriptor-set.md sec. 1)

def nbytes(bits):
    return (bits + 7) // 8


def words(bits):
    return (bits + 63) // 64


def rand_bits(rng, bits):
    b = bytearray(rng.getrandbits(8) for _ in range(nbytes(bits)))
    if bits % 8:
        b[-1] &= (1 << (bits % 8)) - 1
    return bytes(b)


def get_bit(s, i):
    return (s[i // 8] >> (i % 8)) & 1


def set_bit(s, i, v):
    b = bytearray(s)
    if v:
        b[i // 8] |= 1 << (i % 8)
    else:
        b[i // 8] &= ~(1 << (i % 8)) & 0xFF
    return bytes(b)


def flip(rng, s, bits, k, keep=()):
    """s with k distinct bits flipped, none of them in `keep`."""
    choices = [i for i in range(bits) if i not in set(keep)]
    b = s
    for i in rng.sample(choices, k):
        b = set_bit(b, i, 1 - get_bit(b, i))
    return b


def hamming(a, b):
    return bin(int.from_bytes(a, "little") ^ int.from_bytes(b, "little")).count("1")


def one_hot(n, k):
    return set_bit(bytes(nbytes(n)), k, 1)


# ---------------------------------------------------------------- layouts (descriptor-set.md sec. 3, cues.md sec. 4)

HISTORY = [{"program": "make_index_examples.py", "version": "1.0", "argv": ["make_index_examples.py"],
            "time": "2026-12-13T00:00:00Z", "details": {}},
           {"program": "vpr-index", "version": "0.1.0", "argv": ["vpr-index", "db.vprs", "-o", "db.vpri"],
            "time": "2026-12-13T00:00:01Z", "details": {"note": "written by make_index_examples.py"}}]


def layout(desc, bits, cues=(), cue_bits=0, cue_values=()):
    return {"descriptor": {"type": desc, "bits": bits, "base_bits": bits},
            "cues": list(cues), "cue_bits": cue_bits, "cue_values": list(cue_values),
            "extractor": {"descriptor": desc, "max_features": 500}, "history": HISTORY}


ORB = layout("orb", 256)
LABEL_CUE = {"name": "label", "spec": "label:10,weight=3,mode=weighted", "bits": 10, "weight": 3,
             "mode": "weighted", "offset": 0, "params": {"classes": 10, "map": "labels/{stem}.png"}}
ORB_LABEL = layout("orb", 256, cues=[LABEL_CUE], cue_bits=10, cue_values=["label"])
ODD = layout("brisk", 200)  # 200 bits: 56 padding bits in the 4th word of a row
# Two weighted cues, the first of weight 0: rows hold only the second one's segment (sec. 4), from bit 0.
LABEL0_CUE = {"name": "label", "spec": "label:12,weight=0,mode=weighted", "bits": 12, "weight": 0,
              "mode": "weighted", "offset": 0, "params": {"classes": 12, "map": "labels/{stem}.png"}}
DEPTH_CUE = {"name": "depth", "spec": "depth:6,min=0,max=30,weight=2,mode=weighted", "bits": 5, "weight": 2,
             "mode": "weighted", "offset": 12,
             "params": {"intervals": 6, "map": "depth/{stem}.tiff", "min": 0, "max": 30, "scale": 1}}
ORB_LABEL0_DEPTH = layout("orb", 256, cues=[LABEL0_CUE, DEPTH_CUE], cue_bits=17, cue_values=["label", "depth"])


def weighted_cues(lay):
    return [c for c in lay["cues"] if c["mode"] == "weighted" and c["weight"] > 0]


def row_words(lay):
    """R (index.md sec. 4): the descriptor words, then one segment per weighted cue of weight > 0."""
    return words(lay["descriptor"]["bits"]) + sum(words(c["bits"]) for c in weighted_cues(lay))


def cue_slice(cue_string, offset, bits):
    out = bytes(nbytes(bits))
    for i in range(bits):
        out = set_bit(out, i, get_bit(cue_string, offset + i))
    return out


def row(lay, desc, cue=b""):
    """A row of R words as bytes (little-endian words, so the packed string padded to whole words)."""
    r = desc + bytes(8 * words(lay["descriptor"]["bits"]) - len(desc))
    for c in weighted_cues(lay):
        seg = cue_slice(cue, c["offset"], c["bits"])
        r += seg + bytes(8 * words(c["bits"]) - len(seg))
    assert len(r) == 8 * row_words(lay)
    return r


def set_row_bit(lay, desc, cue, b, v):
    """Sets row bit b (sec. 4: descriptor words, then the cue segments) in the descriptor or cue string."""
    w = words(lay["descriptor"]["bits"])
    if b < 64 * w:
        if b < lay["descriptor"]["bits"]:
            return set_bit(desc, b, v), cue
        assert v == 0, "a padding bit"
        return desc, cue
    for c in weighted_cues(lay):
        if b < 64 * (w + words(c["bits"])):
            i = b - 64 * w
            if i < c["bits"]:
                return desc, set_bit(cue, c["offset"] + i, v)
            assert v == 0, "a padding bit"
            return desc, cue
        w += words(c["bits"])
    raise AssertionError("bit %d is not below 64 R" % b)


def distance(lay, a_desc, a_cue, b_desc, b_cue):
    """Hamming distance of the descriptors + weight x Hamming distance of each weighted cue (cues.md sec. 4)."""
    d = hamming(a_desc, b_desc)
    for c in weighted_cues(lay):
        d += c["weight"] * hamming(cue_slice(a_cue, c["offset"], c["bits"]), cue_slice(b_cue, c["offset"], c["bits"]))
    return d


# ---------------------------------------------------------------- the file (index.md sec. 1-5)

class Db:
    """A database: images (id, name, width, height) with their descriptors (and cue strings)."""

    def __init__(self, lay, images):
        self.lay = lay
        self.images = images  # dicts: id, name, width, height, desc: [bytes], cue: [bytes]

    def counts(self):
        return [len(i["desc"]) for i in self.images]


def header_json(method, params, lay, images, descriptors, extra=None):
    h = {"method": method, "params": params, "layout": lay, "images": images, "descriptors": descriptors,
         "build_seconds": 0.25}
    h.update(extra or {})
    return json.dumps(h, separators=(",", ":")).encode()


def table_entry(id_, width, height, count, name):
    name = name.encode() if isinstance(name, str) else name
    return struct.pack("<QIIII", id_, width, height, count, len(name)) + name


def image_table(db):
    return b"".join(table_entry(i["id"], i["width"], i["height"], len(i["desc"]), i["name"]) for i in db.images)


def names_digest(names):
    """index.md sec. 2.1: CRC-32 of every database image name, each followed by LF, as 8 hex digits."""
    return "%08x" % zlib.crc32(b"".join((n.encode() if isinstance(n, str) else n) + b"\n" for n in names))


def shard_key(index, count, first, images, digest, content=None):
    shard = {"index": index, "count": count, "first": first, "images": images, "digest": digest}
    if content is not None:  # index 1.4: the CRC-32 of the database's records (sec. 2.1)
        shard["content"] = content
    return {"shard": shard}


def bf_payload(db, rows=None, r=None):
    all_rows = [row(db.lay, d, c) for img in db.images for d, c in zip(img["desc"], cues_of(db, img))]
    n = len(all_rows) if rows is None else rows
    return struct.pack("<QI", n, row_words(db.lay) if r is None else r) + b"".join(all_rows)


def mih_payload(db, widths, picked, r=None, rows=None, m=None, order=None):
    """index.md sec. 4.5: row words, substring count and widths, the bit order (1.3: `order` given),
    the count the layout was learned for, the rows."""
    all_rows = [row(db.lay, d, c) for img in db.images for d, c in zip(img["desc"], cues_of(db, img))]
    n = len(all_rows) if rows is None else rows
    return (struct.pack("<II", row_words(db.lay) if r is None else r, len(widths) if m is None else m) +
            b"".join(struct.pack("<I", w) for w in widths) +
            (b"" if order is None else b"".join(struct.pack("<I", b) for b in order)) +
            struct.pack("<QQ", picked, n) + b"".join(all_rows))


def mih_order(bits, seed):
    """A bit order of the 1.3 payload: a seeded permutation of 0 .. bits - 1."""
    order = list(range(bits))
    random.Random(seed).shuffle(order)
    return order


def cues_of(db, img):
    return img["cue"] if db.lay["cue_bits"] else [b""] * len(img["desc"])


def hbst_node_bytes(node, lay):
    if node["kind"] == 1:
        return struct.pack("<BI", 1, node["bit"])
    if node["kind"] == 0:
        entries = node["entries"]
        n = len(entries) if "n" not in node else node["n"]
        out = struct.pack("<BBI", 0, node["splittable"], n)
        for img, kp, r in entries:
            out += struct.pack("<II", img, kp) + r
        return out
    return struct.pack("<B", node["kind"]) + node.get("raw", b"")


def hbst_payload(nodes, lay, r=None, m=None):
    return (struct.pack("<IQ", row_words(lay) if r is None else r, len(nodes) if m is None else m) +
            b"".join(hbst_node_bytes(n, lay) for n in nodes))


def index_file(header, table, payload, version=(1, 0), crc_fix=True, payload_length=None, after=b""):
    data = MAGIC + struct.pack("<HHI", version[0], version[1], len(header)) + header + table + payload
    crc = zlib.crc32(data)
    if not crc_fix:
        crc ^= 0x00010000
    length = len(payload) if payload_length is None else payload_length
    return data + END + struct.pack("<QI", length, crc) + after


# ---------------------------------------------------------------- what queries must return

def bf_mutual_counts(db, q_desc, q_cue, threshold):
    """Per image: query descriptors i whose nearest descriptor j of the image (lowest j on ties) has i as
    its nearest query descriptor (lowest i on ties), at distance <= threshold."""
    counts = []
    for img in db.images:
        cues = cues_of(db, img)
        d = [[distance(db.lay, qd, qc, rd, rc) for rd, rc in zip(img["desc"], cues)] for qd, qc in zip(q_desc, q_cue)]
        count = 0
        for i in range(len(q_desc)):
            if not d[i]:
                continue
            j = min(range(len(d[i])), key=lambda k: (d[i][k], k))
            back = min(range(len(q_desc)), key=lambda k: (d[k][j], k))
            if back == i and d[i][j] <= threshold:
                count += 1
        counts.append(count)
    return counts


def hbst_leaves(nodes):
    """The tree of a pre-order node list: returns (root, end) with nested dicts."""
    def parse(k):
        n = nodes[k]
        if n["kind"] == 0:
            return {"leaf": n}, k + 1
        zero, k1 = parse(k + 1)
        one, k2 = parse(k1)
        return {"bit": n["bit"], "children": (zero, one)}, k2
    root, end = parse(0)
    assert end == len(nodes)
    return root


def hbst_match_counts(db, nodes, q_desc, q_cue, threshold):
    """Per image: query descriptors whose single path leads to a leaf holding a descriptor of that image
    within the threshold."""
    root = hbst_leaves(nodes)
    counts = [0] * len(db.images)
    for qd, qc in zip(q_desc, q_cue):
        qrow = row(db.lay, qd, qc)
        t = root
        while "leaf" not in t:
            t = t["children"][get_bit(qrow, t["bit"])]
        hit = set()
        for img, kp, _ in t["leaf"]["entries"]:
            rd = db.images[img]["desc"][kp]
            rc = cues_of(db, db.images[img])[kp]
            if distance(db.lay, qd, qc, rd, rc) <= threshold:
                hit.add(img)
        for img in hit:
            counts[img] += 1
    return counts


def check_tree(db, nodes):
    """Asserts what index.md sec. 4.2 requires of a valid tree (our own examples must be right)."""
    root = hbst_leaves(nodes)
    seen = set()
    bits = 64 * row_words(db.lay)

    def walk(t, path):
        if "leaf" in t:
            for img, kp, r in t["leaf"]["entries"]:
                assert (img, kp) not in seen
                seen.add((img, kp))
                assert r == row(db.lay, db.images[img]["desc"][kp], cues_of(db, db.images[img])[kp])
                for b, v in path:
                    assert get_bit(r, b) == v
            return
        assert t["bit"] < bits and t["bit"] not in [b for b, _ in path]
        walk(t["children"][0], path + [(t["bit"], 0)])
        walk(t["children"][1], path + [(t["bit"], 1)])
    walk(root, [])
    assert seen == {(i, k) for i, img in enumerate(db.images) for k in range(len(img["desc"]))}


def expected_entry(db, method, spec, version="1.0"):
    lay = db.lay
    return {
        "version": version,
        "method": method,
        "spec": spec,
        "layout": {"type": lay["descriptor"]["type"], "bits": lay["descriptor"]["bits"],
                   "base_bits": lay["descriptor"]["base_bits"], "cue_bits": lay["cue_bits"],
                   "cues": [c["name"] for c in lay["cues"]], "row_words": row_words(lay)},
        "history_programs": [h["program"] for h in lay["history"]],
        "images": [{"id": i["id"], "name": i["name"], "width": i["width"], "height": i["height"],
                    "descriptors": len(i["desc"])} for i in db.images],
        "descriptors": sum(db.counts()),
        "queries": [],
    }


def query_entry(score, threshold, q_desc, q_cue, counts):
    return {"score": score, "threshold": threshold, "descriptors": [d.hex() for d in q_desc],
            "cue_bits": [c.hex() for c in q_cue] if any(q_cue) else [], "counts": counts}


# ---------------------------------------------------------------- the examples

def make_db(rng, lay, counts, name="db/%04d.png", cue=None):
    imgs = []
    for p, n in enumerate(counts):
        imgs.append({"id": 100 + p, "name": name % p, "width": 640, "height": 480,
                     "desc": [rand_bits(rng, lay["descriptor"]["bits"]) for _ in range(n)],
                     "cue": [cue(rng) for _ in range(n)] if cue else []})
    return Db(lay, imgs)


def put(folder, name, data):
    with open(os.path.join(folder, name), "wb") as out:
        out.write(data)


def bf_tiny(rng):
    """bf over 3 images (the middle one empty), with exact ties in both directions."""
    db = make_db(rng, ORB, [4, 0, 5])
    img0, img2 = db.images[0]["desc"], db.images[2]["desc"]
    img2[3] = img2[1]  # identical database descriptors: the lower j is the nearest
    q = [flip(rng, img0[0], 256, 5),
         flip(rng, img0[2], 256, 12),
         None,  # a copy of q1: j = 2 sees q1 first (lowest i), so q2 does not count
         flip(rng, img2[1], 256, 8),
         flip(rng, img2[4], 256, 40),  # beyond the threshold
         rand_bits(rng, 256),
         flip(rng, img0[2], 256, 20)]  # img0[2] is nearer to q1: not mutual
    q[2] = q[1]
    qc = [b""] * len(q)
    counts = bf_mutual_counts(db, q, qc, 32)
    assert counts == [2, 0, 1], counts
    e = expected_entry(db, "bf", "bf")
    e["queries"].append(query_entry("mutual", 32, q, qc, counts))
    e["queries"].append(query_entry("mutual", 200, q, qc, bf_mutual_counts(db, q, qc, 200)))
    data = index_file(header_json("bf", {}, db.lay, len(db.images), sum(db.counts())), image_table(db), bf_payload(db))
    return db, data, e


def bf_weighted(rng):
    """bf with a weighted-mode label cue (weight 3, 10 bits): distance d + 3 d_cue."""
    def label(rng_):
        k = rng_.randrange(10)
        return one_hot(10, k)
    db = make_db(rng, ORB_LABEL, [3, 3], cue=label)
    a, ac = db.images[0]["desc"], db.images[0]["cue"]
    b, bc = db.images[1]["desc"], db.images[1]["cue"]
    ac[0], ac[1], ac[2] = one_hot(10, 1), one_hot(10, 2), one_hot(10, 3)
    a[2] = flip(rng, a[1], 256, 4)  # a[2] is 4 bits from a[1] with another label
    bc[0] = one_hot(10, 7)
    q, qc = [], []
    q.append(flip(rng, a[0], 256, 10)); qc.append(ac[0])           # 10: a match
    q.append(flip(rng, a[2], 256, 1)); qc.append(ac[1])            # to a[2]: 1 + 6 = 7, to a[1]: 5 + 0: a[1]
    q.append(flip(rng, b[0], 256, 10)); qc.append(one_hot(10, 8))  # 10 + 6 = 16 > 12: no match
    q.append(flip(rng, b[1], 256, 3)); qc.append(bc[1])            # 3: a match
    q.append(rand_bits(rng, 256)); qc.append(one_hot(10, 0))
    counts = bf_mutual_counts(db, q, qc, 12)
    plain = bf_mutual_counts(Db(ORB, db.images), q, [b""] * len(q), 12)
    assert counts != plain, (counts, plain)  # the cue changes the result
    e = expected_entry(db, "bf", "bf")
    e["queries"].append(query_entry("mutual", 12, q, qc, counts))
    e["queries"].append(query_entry("mutual", 20, q, qc, bf_mutual_counts(db, q, qc, 20)))
    data = index_file(header_json("bf", {}, db.lay, len(db.images), sum(db.counts())), image_table(db), bf_payload(db))
    return db, data, e


def hbst_tree(rng, db, leaves, shape):
    """Fills db's descriptors so that they follow `shape` (pre-order list of ("split", bit) and
    ("leaf", splittable, [image positions], maker)), assigns keypoint indices in order of appearance and
    returns the node list."""
    nodes, next_kp = [], [0] * len(db.images)
    stack = []  # open splits: [bit, children done]
    for item in shape:
        if item[0] == "split":
            nodes.append({"kind": 1, "bit": item[1]})
            stack.append([item[1], 0])
            continue
        _, splittable, owners, maker = item
        # The bit values this leaf's descriptors must have on their path.
        fixed = [(b, done) for b, done in stack]
        entries = []
        for k, img in enumerate(owners):
            made = maker(k)
            d, c = made if isinstance(made, tuple) else (made, b"")
            for b, v in fixed:
                d, c = set_row_bit(db.lay, d, c, b, v)
            kp = next_kp[img]
            next_kp[img] += 1
            db.images[img]["desc"].append(d)
            if db.lay["cue_bits"]:
                db.images[img]["cue"].append(c)
            entries.append((img, kp, row(db.lay, d, c)))
        nodes.append({"kind": 0, "splittable": splittable, "entries": entries})
        while stack:
            stack[-1][1] += 1
            if stack[-1][1] < 2:
                break
            stack.pop()
    leaves.extend(n for n in nodes if n["kind"] == 0)
    return nodes


def hbst_two_leaves(rng):
    """hbst: a root split on bit 37, a splittable 0-leaf of 3 and an unsplittable 1-leaf of 4."""
    db = Db(ORB, [{"id": 200 + p, "name": "db/seq%02d.png" % p, "width": 752, "height": 480, "desc": [], "cue": []}
                  for p in range(3)])
    base = rand_bits(rng, 256)
    # The 1-leaf: base xor disjoint masks, so that no unused bit has half ones (it stayed unsplittable).
    free = [i for i in range(256) if i != 37]
    rng.shuffle(free)
    masks = [free[10 * k:10 * k + 10] for k in range(4)]

    def near_base(k):
        d = base
        for i in masks[k]:
            d = set_bit(d, i, 1 - get_bit(d, i))
        return d
    shape = [("split", 37),
             ("leaf", 1, [0, 1, 0], lambda k: rand_bits(rng, 256)),
             ("leaf", 0, [1, 2, 1, 0], near_base)]
    leaves = []
    nodes = hbst_tree(rng, db, leaves, shape)
    check_tree(db, nodes)
    zero, one = leaves[0]["entries"], leaves[1]["entries"]
    q = [flip(rng, db.images[zero[0][0]]["desc"][zero[0][1]], 256, 6, keep=[37]),   # 0-leaf, image 0
         flip(rng, db.images[zero[1][0]]["desc"][zero[1][1]], 256, 30, keep=[37]),  # 0-leaf, too far
         set_bit(base, 37, 1),                                                       # 10 from every 1-leaf entry
         flip(rng, db.images[one[1][0]]["desc"][one[1][1]], 256, 1, keep=[37]),     # 1 from image 2's entry...
         None,                                                                       # an entry with bit 37 cleared
         rand_bits(rng, 256)]
    q[3] = set_bit(q[3], 37, 1)
    src = db.images[one[0][0]]["desc"][one[0][1]]
    q[4] = set_bit(src, 37, 0)  # distance 1 to a 1-leaf entry, but its path leads to the 0-leaf
    qc = [b""] * len(q)
    counts = hbst_match_counts(db, nodes, q, qc, 24)
    e = expected_entry(db, "hbst", "hbst:delta=0.1,leaf=4")
    e["queries"].append(query_entry("matches", 24, q, qc, counts))
    e["queries"].append(query_entry("matches", 1, q, qc, hbst_match_counts(db, nodes, q, qc, 1)))
    e["queries"].append(query_entry("matches", 256, q, qc, hbst_match_counts(db, nodes, q, qc, 256)))
    # The single path matters: q4 is 1 bit from a 1-leaf entry of image 1 but is routed to the 0-leaf.
    everywhere = [{"kind": 0, "splittable": 1, "entries": leaves[0]["entries"] + leaves[1]["entries"]}]
    assert e["queries"][1]["counts"] != hbst_match_counts(db, everywhere, q, qc, 1)
    # An image is voted for once per query descriptor, however many of its entries match (q2 is within
    # 10 bits of both 1-leaf entries of image 1).
    pairs = sum(1 for d in (q[2], q[3]) for img, kp, _ in one
                if img == 1 and hamming(d, db.images[img]["desc"][kp]) <= 24)
    assert pairs == 4 and e["queries"][0]["counts"][1] == 2, (pairs, e["queries"][0]["counts"])
    params = {"delta": 0.1, "leaf": 4}
    data = index_file(header_json("hbst", params, db.lay, len(db.images), sum(db.counts())), image_table(db),
                      hbst_payload(nodes, db.lay))
    return db, nodes, data, e


def hbst_deep(rng):
    """hbst, two levels: root split 5, its 0-subtree a split on 100 with two leaves, its 1-subtree a leaf;
    one image has no descriptors."""
    db = Db(ORB, [{"id": p, "name": "ref/%03d.jpg" % p, "width": 1241, "height": 376, "desc": [], "cue": []}
                  for p in range(4)])
    shape = [("split", 5),
             ("split", 100),
             ("leaf", 1, [0, 3, 0], lambda k: rand_bits(rng, 256)),
             ("leaf", 1, [3, 3], lambda k: rand_bits(rng, 256)),
             ("leaf", 1, [0, 1], lambda k: rand_bits(rng, 256))]
    leaves = []
    nodes = hbst_tree(rng, db, leaves, shape)
    check_tree(db, nodes)
    q = []
    for leaf in leaves:
        for img, kp, _ in leaf["entries"]:
            q.append(flip(rng, db.images[img]["desc"][kp], 256, 8, keep=[5, 100]))
    a = db.images[0]["desc"][0]
    q.append(set_bit(a, 100, 1 - get_bit(a, 100)))  # one bit from an entry, in the other leaf
    q.append(rand_bits(rng, 256))
    qc = [b""] * len(q)
    e = expected_entry(db, "hbst", "hbst:delta=0.25,leaf=3")
    counts = hbst_match_counts(db, nodes, q, qc, 20)
    e["queries"].append(query_entry("matches", 20, q, qc, counts))
    data = index_file(header_json("hbst", {"delta": 0.25, "leaf": 3}, db.lay, len(db.images), sum(db.counts())),
                      image_table(db), hbst_payload(nodes, db.lay))
    return data, e


def hbst_single_leaf(rng):
    """hbst whose tree is one leaf (M = 1), default parameters written out."""
    db = make_db(rng, ORB, [2, 1], name="q/%d.png")
    entries = [(p, k, row(ORB, d)) for p, img in enumerate(db.images) for k, d in enumerate(img["desc"])]
    nodes = [{"kind": 0, "splittable": 1, "entries": entries}]
    check_tree(db, nodes)
    q = [flip(rng, db.images[1]["desc"][0], 256, 3), rand_bits(rng, 256)]
    qc = [b""] * len(q)
    e = expected_entry(db, "hbst", "hbst:delta=0.1,leaf=50")
    e["queries"].append(query_entry("matches", 10, q, qc, hbst_match_counts(db, nodes, q, qc, 10)))
    data = index_file(header_json("hbst", {"delta": 0.1, "leaf": 50}, db.lay, 2, 3), image_table(db),
                      hbst_payload(nodes, db.lay))
    return data, e


def hbst_empty():
    """hbst over no images: one empty leaf."""
    db = Db(ORB, [])
    e = expected_entry(db, "hbst", "hbst:delta=0.1,leaf=50")
    nodes = [{"kind": 0, "splittable": 1, "entries": []}]
    data = index_file(header_json("hbst", {"delta": 0.1, "leaf": 50}, ORB, 0, 0), b"", hbst_payload(nodes, ORB))
    return data, e


def bf_empty():
    """bf over no images at all."""
    db = Db(ORB, [])
    e = expected_entry(db, "bf", "bf")
    data = index_file(header_json("bf", {}, ORB, 0, 0), b"", bf_payload(db))
    return data, e


def thermometer(intervals, k):
    s = bytes(nbytes(intervals - 1))
    for i in range(k):
        s = set_bit(s, i, 1)
    return s


def label_depth(label, depth):
    """A 17-bit cue string: a 12-bit one-hot label at 0, a 5-bit thermometer depth (6 intervals) at 12."""
    s = one_hot(17, label)
    t = thermometer(6, depth)
    for i in range(5):
        s = set_bit(s, 12 + i, get_bit(t, i))
    return s


def bf_weight_zero_cue(rng):
    """bf with two weighted cues, a label of weight 0 (not in the rows) and a depth of weight 2 at cue bit
    offset 12 (its row segment starts at bit 0 of word 4): distance d + 2 d_depth."""
    db = make_db(rng, ORB_LABEL0_DEPTH, [3, 2], cue=lambda r: label_depth(r.randrange(12), r.randrange(6)))
    a, ac = db.images[0]["desc"], db.images[0]["cue"]
    b, bc = db.images[1]["desc"], db.images[1]["cue"]
    ac[0], ac[1], ac[2] = label_depth(1, 0), label_depth(2, 5), label_depth(3, 2)
    bc[0], bc[1] = label_depth(4, 1), label_depth(4, 3)
    q, qc = [], []
    q.append(flip(rng, a[0], 256, 6)); qc.append(label_depth(9, 0))   # 6: a match (the label has weight 0)
    q.append(flip(rng, a[1], 256, 6)); qc.append(label_depth(2, 1))   # 6 + 2 x 4 = 14 > 12
    q.append(flip(rng, a[2], 256, 9)); qc.append(label_depth(3, 1))   # 9 + 2 x 1 = 11
    q.append(flip(rng, b[1], 256, 2)); qc.append(label_depth(4, 0))   # 2 + 2 x 3 = 8
    q.append(flip(rng, b[0], 256, 11)); qc.append(label_depth(0, 1))  # 11: a match
    counts = bf_mutual_counts(db, q, qc, 12)
    assert counts != bf_mutual_counts(Db(ORB, db.images), q, [b""] * len(q), 12)
    e = expected_entry(db, "bf", "bf")
    e["queries"].append(query_entry("mutual", 12, q, qc, counts))
    e["queries"].append(query_entry("mutual", 8, q, qc, bf_mutual_counts(db, q, qc, 8)))
    data = index_file(header_json("bf", {}, db.lay, len(db.images), sum(db.counts())), image_table(db), bf_payload(db))
    return data, e


def hbst_weighted_cue(rng):
    """hbst over the weighted label layout, split on row bit 259: bit 3 of the cue segment (label 3)."""
    db = Db(ORB_LABEL, [{"id": p, "name": "db/%d.png" % p, "width": 640, "height": 480, "desc": [], "cue": []}
                        for p in range(2)])
    others = [0, 1, 2, 4, 5]
    shape = [("split", 256 + 3),
             ("leaf", 1, [0, 1, 0, 1], lambda k: (rand_bits(rng, 256), one_hot(10, others[k]))),
             ("leaf", 1, [1, 0], lambda k: (rand_bits(rng, 256), one_hot(10, 3)))]
    leaves = []
    nodes = hbst_tree(rng, db, leaves, shape)
    check_tree(db, nodes)
    q, qc = [], []
    for img, kp, _ in leaves[0]["entries"] + leaves[1]["entries"]:
        q.append(flip(rng, db.images[img]["desc"][kp], 256, 5))
        qc.append(db.images[img]["cue"][kp])
    img, kp, _ = leaves[0]["entries"][0]
    q.append(db.images[img]["desc"][kp]); qc.append(one_hot(10, 3))  # distance 6, but routed to the 1-leaf
    img, kp, _ = leaves[0]["entries"][1]
    q.append(db.images[img]["desc"][kp]); qc.append(one_hot(10, 9))  # distance 6, in the 0-leaf
    counts = hbst_match_counts(db, nodes, q, qc, 5)
    assert counts != hbst_match_counts(db, nodes, q, qc, 6)
    e = expected_entry(db, "hbst", "hbst:delta=0.5,leaf=2")
    e["queries"].append(query_entry("matches", 5, q, qc, counts))
    e["queries"].append(query_entry("matches", 6, q, qc, hbst_match_counts(db, nodes, q, qc, 6)))
    data = index_file(header_json("hbst", {"delta": 0.5, "leaf": 2}, db.lay, len(db.images), sum(db.counts())),
                      image_table(db), hbst_payload(nodes, db.lay))
    return data, e


def future_minor(db):
    """Version 1.1 with header keys 1.0 does not know (top level, in params and in the layout)."""
    lay = dict(db.lay, future_layout_key={"x": 1})
    header = header_json("bf", {}, lay, len(db.images), sum(db.counts()),
                         extra={"future_key": {"nested": [1, 2, 3]}, "comment": "written by a newer vpr-index"})
    e = expected_entry(db, "bf", "bf", version="1.1")
    return index_file(header, image_table(db), bf_payload(db), version=(1, 1)), e


def main():
    os.makedirs(VALID, exist_ok=True)
    os.makedirs(INVALID, exist_ok=True)
    for folder in (VALID, INVALID):  # the folders hold exactly what this script writes
        for name in os.listdir(folder):
            if name.endswith(".vpri"):
                os.remove(os.path.join(folder, name))
    rng = random.Random(20260613)

    # ---- valid
    expected = {}

    def good(name, data, entry):
        put(VALID, name, data)
        expected[name] = entry

    tiny, tiny_data, e = bf_tiny(rng)
    good("bf-tiny.vpri", tiny_data, e)
    weighted, weighted_data, e = bf_weighted(rng)
    good("bf-weighted-cue.vpri", weighted_data, e)
    hb, hb_nodes, hb_data, e = hbst_two_leaves(rng)
    good("hbst-two-leaves.vpri", hb_data, e)
    good("hbst-deep.vpri", *hbst_deep(rng))
    good("hbst-single-leaf.vpri", *hbst_single_leaf(rng))
    good("bf-empty.vpri", *bf_empty())
    fm_data, e = future_minor(tiny)
    e["queries"] = expected["bf-tiny.vpri"]["queries"]
    good("future-minor.vpri", fm_data, e)
    good("bf-weight-zero-cue.vpri", *bf_weight_zero_cue(rng))
    good("hbst-weighted-cue.vpri", *hbst_weighted_cue(rng))
    good("hbst-empty.vpri", *hbst_empty())
    # mih (index 1.2): bf's databases and queries, so bf's counts; auto widths, and unequal fixed ones.
    e = dict(expected["bf-tiny.vpri"], version="1.2", method="mih", spec="mih:substrings=auto")
    good("mih-tiny.vpri", index_file(header_json("mih", {"substrings": "auto"}, ORB, 3, n_tiny_db(tiny)), image_table(tiny),
                                     mih_payload(tiny, [16] * 16, 9), version=(1, 2)), e)
    e = dict(expected["bf-weighted-cue.vpri"], version="1.2", method="mih", spec="mih:substrings=5")
    good("mih-weighted-cue.vpri",
         index_file(header_json("mih", {"substrings": 5}, ORB_LABEL, 2, n_tiny_db(weighted)), image_table(weighted),
                    mih_payload(weighted, [60, 60, 60, 60, 16], 0), version=(1, 2)), e)
    # shards (index 1.3, sec. 2.1): the tiny database as a whole (0 of 1, its digest) and as shard 1 of 2
    # of a database of 6 images (positions 3..5), whose digest this file alone cannot check.
    tiny_digest = names_digest(i["name"] for i in tiny.images)
    e = dict(expected["bf-tiny.vpri"], version="1.3", shard=shard_key(0, 1, 0, 3, tiny_digest)["shard"])
    good("bf-whole-1.3.vpri", index_file(header_json("bf", {}, ORB, 3, n_tiny_db(tiny), extra=shard_key(0, 1, 0, 3, tiny_digest)),
                                         image_table(tiny), bf_payload(tiny), version=(1, 3)), e)
    e = dict(expected["bf-tiny.vpri"], version="1.3", shard=shard_key(1, 2, 3, 6, "0badcafe")["shard"])
    good("bf-shard-1-of-2.vpri", index_file(header_json("bf", {}, ORB, 3, n_tiny_db(tiny), extra=shard_key(1, 2, 3, 6, "0badcafe")),
                                            image_table(tiny), bf_payload(tiny), version=(1, 3)), e)
    # index 1.4: the shard's content digest, which no file alone can check (the records' keypoints
    # are not in an index); a reader keeps it for vpr-merge.
    e = dict(expected["bf-tiny.vpri"], version="1.4", shard=shard_key(1, 2, 3, 6, "0badcafe", "12345678")["shard"])
    good("bf-shard-1-of-2-content.vpri",
         index_file(header_json("bf", {}, ORB, 3, n_tiny_db(tiny), extra=shard_key(1, 2, 3, 6, "0badcafe", "12345678")),
                    image_table(tiny), bf_payload(tiny), version=(1, 4)), e)
    expected["bf-tiny.vpri"]["shard"] = shard_key(0, 1, 0, 3, tiny_digest)["shard"]  # 1.0: the whole database
    # mih (index 1.3): the same databases with a learned bit order (here seeded permutations; any
    # order gives bf's answer), and a fixed count with the row count its order was learned for.
    e = dict(expected["bf-tiny.vpri"], version="1.3", method="mih", spec="mih:substrings=auto")
    good("mih13-tiny.vpri", index_file(header_json("mih", {"substrings": "auto"}, ORB, 3, n_tiny_db(tiny)),
                                       image_table(tiny), mih_payload(tiny, [16] * 16, 9, order=mih_order(256, 13)),
                                       version=(1, 3)), e)
    e = dict(expected["bf-weighted-cue.vpri"], version="1.3", method="mih", spec="mih:substrings=5")
    good("mih13-weighted-cue.vpri",
         index_file(header_json("mih", {"substrings": 5}, ORB_LABEL, 2, n_tiny_db(weighted)), image_table(weighted),
                    mih_payload(weighted, [60, 60, 60, 60, 16], 6, order=mih_order(256, 5)), version=(1, 3)), e)
    with open(os.path.join(VALID, "EXPECTED.json"), "w") as out:
        json.dump({"files": expected}, out, indent=1, sort_keys=True)
        out.write("\n")

    # ---- invalid: every reader must reject these. The CRC is right unless the case is about the CRC,
    # so that the structural check is what rejects them.
    rows = []

    def bad(name, data, kind, message):
        put(INVALID, name, data)
        rows.append((name, kind, message))

    n_tiny = sum(tiny.counts())
    tiny_header = header_json("bf", {}, ORB, len(tiny.images), n_tiny)
    tiny_table = image_table(tiny)
    tiny_payload = bf_payload(tiny)

    def tiny_file(header=tiny_header, table=tiny_table, payload=tiny_payload, **kw):
        return index_file(header, table, payload, **kw)

    n_hb = sum(hb.counts())
    hb_header = header_json("hbst", {"delta": 0.1, "leaf": 4}, ORB, len(hb.images), n_hb)
    hb_table = image_table(hb)

    def hb_file(nodes, header=hb_header, **kw):
        return index_file(header, hb_table, hbst_payload(nodes, ORB, **kw))

    def hb_mutated(change):
        nodes = json_copy(hb_nodes)
        change(nodes)
        return hb_file(nodes)

    # preamble, header
    bad("empty-file.vpri", b"", "truncated", "input ends inside magic")
    bad("bad-magic.vpri", b"\x89VPRIY\r\n" + tiny_data[8:], "format", "not an index file (wrong magic bytes)")
    bad("descriptor-set-magic.vpri", b"\x89VPRDS\r\n" + tiny_data[8:], "format", "not an index file")
    bad("newer-major.vpri", tiny_file(version=(2, 0)), "version", "2.0 is newer than this program reads (1.4)")
    bad("newer-major-2.3.vpri", tiny_file(version=(2, 3)), "version", "2.3 is newer than this program reads (1.4)")
    bad("version-0.vpri", tiny_file(version=(0, 9)), "format", "0.9 does not exist")
    header_start = 16
    bad("truncated-preamble.vpri", tiny_data[:14], "truncated", "input ends inside header length")
    bad("truncated-header.vpri", tiny_data[:header_start + len(tiny_header) // 2], "truncated",
        "input ends inside header (")
    bad("huge-header-length.vpri", (MAGIC + struct.pack("<HHI", 1, 0, 0xFFFFFFFF) + b"{}" * 12)[:40], "format",
        "exceeds 64 MiB")
    bad("header-not-json.vpri", tiny_file(header=b'{"method":"bf",'), "format", "parse error")
    bad("header-not-object.vpri", tiny_file(header=b'["bf"]'), "format", "header is not a JSON object")
    # Nested deeper than the JSON limit (formats/README.md, "JSON"), with a valid checksum.
    bad("header-too-deep.vpri", tiny_file(header=tiny_header[:-1] + b',"deep":' + b"[" * 200 + b"]" * 200 + b"}"),
        "format", "header: JSON nested deeper than 129 levels")
    bad("header-missing-layout.vpri", tiny_file(header=header_json_without("layout", tiny_header)), "format",
        "key 'layout' not found")
    bad("unknown-method.vpri", tiny_file(header=header_json("nosuch", {}, ORB, 3, n_tiny)), "format",
        "unknown search method 'nosuch'")
    bad_layout = dict(ORB, cues=[dict(LABEL_CUE, offset=2)], cue_bits=12)
    bad("layout-cue-gap.vpri", tiny_file(header=header_json("bf", {}, bad_layout, 3, n_tiny)), "format",
        "gap or overlap")
    bad("hbst-leaf-zero.vpri", hb_file(hb_nodes, header=header_json("hbst", {"delta": 0.1, "leaf": 0}, ORB, 3, n_hb)),
        "format", "parameter leaf must be in [1, ")
    bad("hbst-delta-too-big.vpri",
        hb_file(hb_nodes, header=header_json("hbst", {"delta": 0.75, "leaf": 4}, ORB, 3, n_hb)), "format",
        "parameter delta must be in (0, 0.5]")
    bad("hbst-delta-zero.vpri",
        hb_file(hb_nodes, header=header_json("hbst", {"delta": 0, "leaf": 4}, ORB, 3, n_hb)), "format",
        "parameter delta must be in (0, 0.5]")
    bad("hbst-leaf-not-integer.vpri",
        hb_file(hb_nodes, header=header_json("hbst", {"delta": 0.1, "leaf": 4.5}, ORB, 3, n_hb)), "format",
        "parameter leaf must be an integer")

    # image table
    table_start = header_start + len(tiny_header)
    first_entry = len(image_table(Db(ORB, tiny.images[:1])))
    bad("truncated-image-table.vpri", tiny_data[:table_start + first_entry + 10], "truncated",
        "inside image table entry 1")
    bad("table-descriptor-sum.vpri", tiny_file(header=header_json("bf", {}, ORB, 3, n_tiny + 1),
                                               payload=bf_payload(tiny, rows=n_tiny + 1) + bytes(32)),
        "format", "image table holds 9 descriptors, header says 10")
    tab = dict(tiny.images[2], name="db/with\ttab.png")
    tab_db = Db(ORB, tiny.images[:2] + [tab])
    bad("image-name-tab.vpri", tiny_file(table=image_table(tab_db)), "format",
        "image table entry 2: image name")
    nl = dict(tiny.images[0], name="db/line\nbreak.png")
    bad("image-name-newline.vpri", tiny_file(table=image_table(Db(ORB, [nl] + tiny.images[1:]))), "format",
        "contains a line break")
    bad("huge-name-length.vpri", tiny_file(table=struct.pack("<QIIII", 0, 1, 1, 4, 0xFFFFFFF0) + b"x" * 64),
        "format", "exceeds 64 KiB")
    huge_images = header_json("bf", {}, ORB, 0xFFFFFFFF, n_tiny)
    bad("huge-image-count.vpri", tiny_file(header=huge_images)[:header_start + len(huge_images) + len(tiny_table)],
        "truncated", "inside image table entry 3")
    # A count must be a whole number (sec. 2: "counts, equal to the image table's").
    bad("header-images-not-integer.vpri", tiny_file(header=header_json("bf", {}, ORB, 3.5, n_tiny)), "format",
        "images")
    bad("image-count-too-big.vpri", tiny_file(header=header_json("bf", {}, ORB, 1 << 40, n_tiny)), "format",
        "image count out of range")

    # bf payload
    payload_start = table_start + len(tiny_table)
    bad("truncated-payload.vpri", tiny_data[:payload_start + 12 + 32 * 3 + 5], "truncated", "inside bf payload rows")
    bad("truncated-trailer.vpri", tiny_data[:-5], "truncated", "inside end record")
    bad("no-trailer.vpri", tiny_data[:-16], "truncated", "inside end record")
    bad("bf-row-count.vpri", tiny_file(payload=bf_payload(tiny, rows=n_tiny - 1)[:-32]), "format",
        "8 rows, the image table has 9 descriptors")
    bad("bf-row-words.vpri", tiny_file(payload=struct.pack("<QI", n_tiny, 5) + bytes(40 * n_tiny)), "format",
        "rows of 5 words, the layout needs 4")
    bad("bf-weighted-row-words.vpri",
        index_file(header_json("bf", {}, ORB_LABEL, 2, sum(weighted.counts())), image_table(weighted),
                   struct.pack("<QI", 6, 4) + bytes(32 * 6)), "format", "rows of 4 words, the layout needs 5")
    bad("bf-weight-zero-row-words.vpri",  # a writer that gave the weight-0 cue a segment
        index_file(header_json("bf", {}, ORB_LABEL0_DEPTH, 1, 2), table_entry(0, 1, 1, 2, "a"),
                   struct.pack("<QI", 2, 6) + bytes(48 * 2)), "format", "rows of 6 words, the layout needs 5")
    odd = make_db(random.Random(5), ODD, [2, 1])
    odd_payload = bytearray(bf_payload(odd))
    odd_payload[12 + 32 + 25] = 0x40  # row 1, byte 25: bit 206 of a 200-bit row
    bad("bf-padding-bit.vpri", index_file(header_json("bf", {}, ODD, 2, 3), image_table(odd), bytes(odd_payload)),
        "format", "row 1 has padding bits set")
    wc = bytearray(bf_payload(weighted))
    wc[12 + 40 * 2 + 32 + 1] |= 0x08  # row 2, cue segment, bit 11 of a 10-bit cue string
    bad("bf-cue-padding-bit.vpri", index_file(header_json("bf", {}, ORB_LABEL, 2, 6), image_table(weighted), bytes(wc)),
        "format", "row 2 has padding bits set")
    bad("huge-row-count.vpri",
        index_file(header_json("bf", {}, ORB, 1, 0xFFFFFFFF), table_entry(0, 1, 1, 0xFFFFFFFF, "x"),
                   struct.pack("<QI", 0xFFFFFFFF, 4) + bytes(64))[:-16], "truncated", "inside bf payload rows")

    # trailer
    bad("bad-checksum.vpri", tiny_file(crc_fix=False), "format", "checksum mismatch")
    bad("payload-length-wrong.vpri", tiny_file(payload_length=len(tiny_payload) + 8), "format",
        "the end record says %d" % (len(tiny_payload) + 8))
    bad("payload-extra-bytes.vpri", tiny_file(payload=tiny_payload + bytes(8)), "format",
        "does not end where the end record should start")
    bad("trailing-byte.vpri", tiny_data + b"\0", "format", "unexpected bytes after the end record")

    # hbst payload (the tree of hbst-two-leaves: [split 37, leaf(3), leaf(4)])
    bad("hbst-truncated.vpri", hb_data[:len(hb_data) - 16 - 20], "truncated", "inside hbst payload: node 2")
    bad("hbst-row-words.vpri", hb_file(hb_nodes, r=5), "format", "row words 5, the layout needs 4")
    bad("hbst-no-nodes.vpri", index_file(header_json("hbst", {"delta": 0.1, "leaf": 4}, ORB, 0, 0), b"",
                                         hbst_payload([], ORB)), "format", "node count is 0")
    bad("hbst-bit-out-of-range.vpri", hb_mutated(lambda n: n[0].update(bit=256)), "format",
        "split bit 256 is not below 256")

    def reuse(nodes):
        # root split 37; its 0-subtree splits on 37 again (the 1-side of that is empty).
        nodes[1:1] = [{"kind": 1, "bit": 37}]
        nodes[3:3] = [{"kind": 0, "splittable": 1, "entries": []}]
    bad("hbst-bit-reused.vpri", hb_mutated(reuse), "format", "split bit 37 is used twice on one path")
    bad("hbst-image-out-of-range.vpri", hb_mutated(lambda n: set_entry(n[2], 3, img=3)), "format",
        "image position 3 is not below 3")
    bad("hbst-keypoint-out-of-range.vpri", hb_mutated(lambda n: set_entry(n[2], 1, kp=1)), "format",
        "keypoint index 1 is not below image 2's descriptor count 1")
    # image 1 has 3 descriptors (kp 0 in the 0-leaf, kp 1 and 2 in the 1-leaf): store kp 1 twice
    bad("hbst-descriptor-twice.vpri", hb_mutated(lambda n: set_entry(n[2], 2, kp=1)), "format",
        "descriptor 1 of image 1 is stored twice")

    def drop(nodes):
        del nodes[2]["entries"][3]
    bad("hbst-count-mismatch.vpri", hb_mutated(drop), "format",
        "image 0 has 2 stored descriptors, the image table says 3")

    def extra(nodes):
        nodes[1]["entries"].append(nodes[1]["entries"][0])
    bad("hbst-too-many-entries.vpri", hb_mutated(extra), "format", "leaves hold more descriptors than the image table")
    bad("hbst-unknown-node-kind.vpri", hb_mutated(lambda n: n.insert(1, {"kind": 2})), "format",
        "unknown node kind 2")
    bad("hbst-splittable-flag.vpri", hb_mutated(lambda n: n[1].update(splittable=2)), "format",
        "splittable flag 2 is neither 0 nor 1")

    def wrong_side(nodes):
        # An entry of the 1-leaf (bit 37 = 1) moved to the 0-leaf.
        nodes[1]["entries"].append(nodes[2]["entries"].pop(0))
    bad("hbst-wrong-side.vpri", hb_mutated(wrong_side), "format", "does not follow the path to its leaf (bit 37)")
    bad("hbst-incomplete-tree.vpri", hb_file(hb_nodes[:2], m=2), "format", "2 nodes do not complete the tree")
    bad("hbst-nodes-after-tree.vpri",
        hb_file([hb_nodes[1], hb_nodes[0], hb_nodes[2], {"kind": 0, "splittable": 1, "entries": []}]), "format",
        "the tree ends after 1 nodes, the payload declares 4")
    bad("hbst-huge-node-count.vpri", hb_file(hb_nodes, m=1 << 40), "format", "node count 1099511627776 out of range")
    bad("hbst-node-count-4g.vpri", hb_file(hb_nodes[:2], m=0xFFFFFFFF)[:-16], "truncated",
        "inside hbst payload: node 2")
    bad("hbst-node-count-too-big.vpri", hb_file(hb_nodes, m=0xFFFFFFFF), "format",
        "the tree ends after 3 nodes, the payload declares 4294967295")
    big = hbst_payload([{"kind": 0, "splittable": 1, "n": 0xFFFFFFFF, "entries": [(0, 0, bytes(32))]}], ORB)
    bad("hbst-huge-leaf.vpri",
        index_file(header_json("hbst", {"delta": 0.1, "leaf": 4}, ORB, 1, 0xFFFFFFFF),
                   table_entry(0, 1, 1, 0xFFFFFFFF, "x"), big)[:-16], "truncated", "inside hbst payload: node 0")
    odd_leaf = [{"kind": 0, "splittable": 1,
                 "entries": [(p, k, row(ODD, d)) for p, img in enumerate(odd.images) for k, d in enumerate(img["desc"])]}]
    odd_leaf[0]["entries"][2] = (1, 0, set_bit(odd_leaf[0]["entries"][2][2], 230, 1))
    bad("hbst-padding-bit.vpri",
        index_file(header_json("hbst", {"delta": 0.1, "leaf": 4}, ODD, 2, 3), image_table(odd),
                   hbst_payload(odd_leaf, ODD)), "format", "entry 2: padding bits are set")

    # mih payload (index.md sec. 4.5), on bf-weighted-cue's database (10-bit cue: padding bits)
    mh_header = header_json("mih", {"substrings": "auto"}, ORB_LABEL, 2, n_tiny_db(weighted))
    mh_table = image_table(weighted)

    def mh_file(widths=(64, 64, 64, 64), picked=6, header=mh_header, **kw):
        return index_file(header, mh_table, mih_payload(weighted, list(widths), picked, **kw), version=(1, 2))
    bad("mih-row-words.vpri", mh_file(r=4), "format", "mih payload: row words 4, the layout needs 5")
    bad("mih-no-substrings.vpri", mh_file(widths=()), "format", "mih payload: 0 substrings of 256 descriptor bits")
    bad("mih-width-zero.vpri", mh_file(widths=(64, 64, 64, 0, 64)), "format", "substring 3 of 0 bits")
    bad("mih-width-65.vpri", mh_file(widths=(65, 63, 64, 64)), "format", "substring 0 of 65 bits")
    bad("mih-widths-sum.vpri", mh_file(widths=(64, 64, 64, 63)), "format",
        "substrings of 255 bits in all, the descriptor has 256")
    bad("mih-count-mismatch.vpri", mh_file(header=header_json("mih", {"substrings": 5}, ORB_LABEL, 2, 6)), "format",
        "4 substrings, the parameters say 5")
    bad("mih-bad-parameter.vpri", mh_file(header=header_json("mih", {"substrings": "many"}, ORB_LABEL, 2, 6)),
        "format", "parameter substrings is not a number")
    bad("mih-picked-too-big.vpri", mh_file(picked=7), "format", "substrings picked for 7 of 6 rows")
    bad("mih-fixed-picked.vpri", mh_file(header=header_json("mih", {"substrings": 4}, ORB_LABEL, 2, 6)), "format",
        "a fixed substring count picked for 6 rows")
    bad("mih-row-count.vpri", mh_file(rows=5), "format", "mih payload: 5 rows, the image table has 6 descriptors")
    bad("mih-truncated.vpri", mh_file()[:-16 - 20], "truncated", "mih payload rows")
    w_rows = mih_payload(weighted, [64, 64, 64, 64], 6)
    at = 8 + 16 + 8 + 8 + 5 * 8 * 2 + 4 * 8  # row 2, cue word: its bit 12 is padding
    w_rows = w_rows[:at + 1] + bytes([w_rows[at + 1] | 0x10]) + w_rows[at + 2:]
    bad("mih-padding-bit.vpri", index_file(mh_header, mh_table, w_rows, version=(1, 2)), "format",
        "mih payload: row 2 has padding bits set")
    # mih 1.3: the bit order
    twice = mih_order(256, 7)
    twice[200] = twice[3]
    beyond = mih_order(256, 7)
    beyond[17] = 256

    def mh13_file(order, **kw):
        return index_file(mh_header, mh_table, mih_payload(weighted, [64, 64, 64, 64], 6, order=order, **kw),
                          version=(1, 3))
    bad("mih13-order-twice.vpri", mh13_file(twice), "format",
        "mih payload: bit order entry 200 is %d, a bit already placed" % twice[3])
    bad("mih13-order-beyond.vpri", mh13_file(beyond), "format",
        "mih payload: bit order entry 17 is 256, beyond the 256 descriptor bits")
    whole = mh13_file(mih_order(256, 7))
    order_at = len(whole) - 16 - len(mih_payload(weighted, [64, 64, 64, 64], 6, order=mih_order(256, 7))) + 8 + 16
    bad("mih13-order-truncated.vpri", whole[:order_at + 40], "truncated", "mih payload bit order")

    # shards (index 1.3, sec. 2.1)
    def shard_file(shard, **kw):
        h = json.loads(tiny_header)
        h["shard"] = shard
        return tiny_file(header=json.dumps(h, separators=(",", ":")).encode(), version=(1, 3), **kw)

    good_digest = names_digest(i["name"] for i in tiny.images)
    bad("shard-not-object.vpri", shard_file([0, 1]), "format", "header: shard is not an object")
    bad("shard-index-missing.vpri", shard_file({"count": 1, "first": 0, "images": 3, "digest": good_digest}), "format",
        "shard.index is not an unsigned integer")
    bad("shard-count-zero.vpri", shard_file({"index": 0, "count": 0, "first": 0, "images": 3, "digest": good_digest}),
        "format", "shard count 0 is not in 1..1048576")
    bad("shard-index-too-big.vpri", shard_file({"index": 2, "count": 2, "first": 3, "images": 6, "digest": good_digest}),
        "format", "shard 2 of 2 (shards are numbered from 0)")
    bad("shard-wrong-block.vpri", shard_file({"index": 1, "count": 2, "first": 2, "images": 6, "digest": good_digest}),
        "format", "shard 1 of 2 over 6 images holds positions 3 to 6 (exclusive), not 2 and 3 images")
    bad("shard-wrong-size.vpri", shard_file({"index": 0, "count": 2, "first": 0, "images": 8, "digest": good_digest}),
        "format", "shard 0 of 2 over 8 images holds positions 0 to 4 (exclusive), not 0 and 3 images")
    bad("shard-digest-not-hex.vpri", shard_file({"index": 0, "count": 1, "first": 0, "images": 3, "digest": "0BADCAFE"}),
        "format", "shard.digest '0BADCAFE' is not 8 lowercase hex digits")
    bad("shard-digest-mismatch.vpri", shard_file({"index": 0, "count": 1, "first": 0, "images": 3, "digest": "0badcafe"}),
        "format", "shard.digest 0badcafe is not the digest of the image table (" + good_digest + ")")
    bad("shard-content-not-hex.vpri",
        shard_file({"index": 0, "count": 1, "first": 0, "images": 3, "digest": good_digest, "content": "cafe"}),
        "format", "shard.content 'cafe' is not 8 lowercase hex digits")

    with open(os.path.join(INVALID, "EXPECTED.tsv"), "w") as out:
        out.write("# file\terror kind (truncated|version|format)\ta substring of the message\n")
        for r in sorted(rows):
            out.write("\t".join(r) + "\n")


def n_tiny_db(db):
    return sum(db.counts())


def json_copy(nodes):
    return [dict(n, entries=list(n["entries"])) if n["kind"] == 0 else dict(n) for n in nodes]


def set_entry(node, i, img=None, kp=None):
    e = node["entries"][i]
    node["entries"][i] = (e[0] if img is None else img, e[1] if kp is None else kp, e[2])


def header_json_without(key, header):
    h = json.loads(header)
    del h[key]
    return json.dumps(h, separators=(",", ":")).encode()


if __name__ == "__main__":
    main()
