#!/usr/bin/env python3
"""Writes formats/examples/valid/ and formats/examples/invalid/ from the specs alone.

This is an independent implementation of the descriptor-set encodings (formats/descriptor-set*.md)
in plain Python (standard library; h5py + numpy for the HDF5 examples), so the conformance test
checks the C++ readers against a second writer. Deterministic: run it again and the stream and text
files come out byte-identical.

    python3 formats/examples/make_examples.py            # writes next to this script
"""
import json
import os
import random
import struct
import sys
import zlib

HERE = os.path.dirname(os.path.abspath(__file__))
VALID = os.path.join(HERE, "valid")
INVALID = os.path.join(HERE, "invalid")
MAGIC = b"\x89VPRDS\r\n"


def header(desc, bits, base_bits=None, cues=(), cue_bits=0, cue_values=()):
    return {
        "descriptor": {"type": desc, "bits": bits, "base_bits": base_bits or bits},
        "cues": list(cues),
        "cue_bits": cue_bits,
        "cue_values": list(cue_values),
        "extractor": {"descriptor": desc, "max_features": 1000},
        "history": [{"program": "make_examples.py", "version": "1.0", "argv": ["make_examples.py"],
                     "time": "2026-12-13T00:00:00Z", "details": {}}],
    }


def rand_bits(rng, bits):
    nbytes = (bits + 7) // 8
    b = bytearray(rng.getrandbits(8) for _ in range(nbytes))
    if bits % 8:
        b[-1] &= (1 << (bits % 8)) - 1
    return bytes(b)


def f32(x):
    return struct.unpack("<f", struct.pack("<f", x))[0]


def images(rng, hdr, counts):
    out = []
    w, k, c = hdr["descriptor"]["bits"], hdr["cue_bits"], len(hdr["cue_values"])
    for i, n in enumerate(counts):
        kps = [[f32(rng.uniform(0, 640)), f32(rng.uniform(0, 480)), 31.0, f32(rng.uniform(0, 360)),
                f32(rng.uniform(0, 0.01)), rng.randrange(8)] for _ in range(n)]
        out.append({
            "id": i, "name": "images/%04d.png" % i, "width": 640, "height": 480, "keypoints": kps,
            "descriptors": [rand_bits(rng, w) for _ in range(n)],
            "cue_values": [[f32(rng.uniform(0, 12)) for _ in range(c)] for _ in range(n)],
            "cue_bits": [rand_bits(rng, k) for _ in range(n)] if k else [],
        })
    return out


def image_payload(img):
    name = img["name"].encode()
    p = struct.pack("<QI", img["id"], len(name)) + name
    p += struct.pack("<III", img["width"], img["height"], len(img["keypoints"]))
    for kp in img["keypoints"]:
        p += struct.pack("<fffffi", *kp)
    p += b"".join(img["descriptors"])
    p += b"".join(struct.pack("<%df" % len(v), *v) for v in img["cue_values"])
    p += b"".join(img["cue_bits"])
    return p


def record(tag, payload):
    return tag + struct.pack("<Q", len(payload)) + payload


def stream(hdr, imgs, version=(1, 0), extra_records=(), end_count=None, crc_fix=True):
    js = json.dumps(hdr, separators=(",", ":")).encode()
    data = MAGIC + struct.pack("<HHI", version[0], version[1], len(js)) + js
    for r in extra_records:
        data += r
    for img in imgs:
        data += record(b"IMG1", image_payload(img))
    crc = zlib.crc32(data) if crc_fix else (zlib.crc32(data) ^ 1)
    count = len(imgs) if end_count is None else end_count
    return data + record(b"END!", struct.pack("<QI", count, crc))


def text(hdr, imgs, version="1.0", end=True):
    lines = [json.dumps({"vpr": "descriptor-set", "encoding": "text", "version": version, "header": hdr},
                        separators=(",", ":"))]
    for img in imgs:
        j = {"id": img["id"], "name": img["name"], "width": img["width"], "height": img["height"],
             "keypoints": img["keypoints"], "descriptors": [d.hex() for d in img["descriptors"]]}
        if hdr["cue_values"]:
            j["cue_values"] = img["cue_values"]
        if hdr["cue_bits"]:
            j["cue_bits"] = [d.hex() for d in img["cue_bits"]]
        lines.append(json.dumps(j, separators=(",", ":")))
    if end:
        lines.append(json.dumps({"end": {"images": len(imgs)}}, separators=(",", ":")))
    return ("\n".join(lines) + "\n").encode()


def hdf5(path, hdr, imgs, mutate=None):
    import h5py
    import numpy as np
    w, k, c = hdr["descriptor"]["bits"], hdr["cue_bits"], len(hdr["cue_values"])
    kp_type = np.dtype([("x", "<f4"), ("y", "<f4"), ("size", "<f4"), ("angle", "<f4"), ("response", "<f4"),
                        ("octave", "<i4")])
    offsets = [0]
    for img in imgs:
        offsets.append(offsets[-1] + len(img["keypoints"]))
    with h5py.File(path, "w", track_order=False) as f:
        f.attrs["vpr_format"] = np.bytes_(b"vpr-descriptor-set")
        f.attrs["version_major"] = np.uint16(1)
        f.attrs["version_minor"] = np.uint16(0)
        f.attrs["header"] = np.bytes_(json.dumps(hdr, separators=(",", ":")).encode())
        f.attrs["descriptor_type"] = np.bytes_(hdr["descriptor"]["type"].encode())
        f.attrs["descriptor_bits"] = np.uint32(w)
        f["images/id"] = np.array([i["id"] for i in imgs], dtype="<u8")
        f.create_dataset("images/name", data=[i["name"] for i in imgs], dtype=h5py.string_dtype("utf-8"))
        f["images/width"] = np.array([i["width"] for i in imgs], dtype="<u4")
        f["images/height"] = np.array([i["height"] for i in imgs], dtype="<u4")
        f["images/keypoint_offset"] = np.array(offsets, dtype="<u8")
        f["keypoints"] = np.array([tuple(kp) for i in imgs for kp in i["keypoints"]], dtype=kp_type)
        nbytes = (w + 7) // 8
        f["descriptors"] = np.frombuffer(b"".join(d for i in imgs for d in i["descriptors"]),
                                         dtype=np.uint8).reshape(-1, nbytes)
        if c:
            f["cues/values"] = np.array([v for i in imgs for v in i["cue_values"]], dtype="<f4").reshape(-1, c)
        if k:
            f["cues/bits"] = np.frombuffer(b"".join(d for i in imgs for d in i["cue_bits"]),
                                           dtype=np.uint8).reshape(-1, (k + 7) // 8)
        if mutate:
            mutate(f)


def put(folder, name, data):
    with open(os.path.join(folder, name), "wb") as out:
        out.write(data)


def main():
    have_h5py = True
    try:
        import h5py  # noqa: F401
    except ImportError:
        have_h5py = False
        print("make_examples.py: h5py not found; HDF5 examples are not rewritten", file=sys.stderr)
    os.makedirs(VALID, exist_ok=True)
    os.makedirs(INVALID, exist_ok=True)
    rng = random.Random(20190520)

    # ---- valid: every reader must accept these, and X.<ext> must equal X.jsonl
    orb = header("orb", 256)
    orb_imgs = images(rng, orb, [5, 0, 3])
    put(VALID, "orb256.vprs", stream(orb, orb_imgs))
    put(VALID, "orb256.jsonl", text(orb, orb_imgs))
    if have_h5py:
        hdf5(os.path.join(VALID, "orb256.h5"), orb, orb_imgs)

    akaze = header("akaze", 486)
    akaze_imgs = images(rng, akaze, [4, 2])
    put(VALID, "akaze486.vprs", stream(akaze, akaze_imgs))
    put(VALID, "akaze486.jsonl", text(akaze, akaze_imgs))

    empty = header("brisk", 512)
    put(VALID, "empty.vprs", stream(empty, []))
    put(VALID, "empty.jsonl", text(empty, []))
    if have_h5py:
        hdf5(os.path.join(VALID, "empty.h5"), empty, [])

    kc = {"name": "kc", "spec": "kc:9x9,weight=2", "bits": 16, "weight": 2, "mode": "append", "offset": 256,
          "params": {"u": 9, "v": 9}}
    label = {"name": "label", "spec": "label:12,weight=8,mode=weighted", "bits": 12, "weight": 8,
             "mode": "weighted", "offset": 0, "params": {"classes": 12}}
    cues = header("brief", 256 + 32, base_bits=256, cues=[kc, label], cue_bits=12, cue_values=["label", "depth"])
    cue_imgs = images(rng, cues, [3, 1])
    put(VALID, "cues.vprs", stream(cues, cue_imgs))
    put(VALID, "cues.jsonl", text(cues, cue_imgs))
    if have_h5py:
        hdf5(os.path.join(VALID, "cues.h5"), cues, cue_imgs)

    # A file of a newer minor version with a record tag this version does not know: skipped.
    put(VALID, "future-minor.vprs", stream(orb, orb_imgs, version=(1, 3), extra_records=[record(b"NOTE", b"hi")]))
    put(VALID, "future-minor.jsonl", text(orb, orb_imgs))

    # ---- invalid: every reader must reject these with the error in EXPECTED.tsv
    expected = []

    def bad(name, data, kind, message):
        put(INVALID, name, data)
        expected.append((name, kind, message))

    good = stream(orb, orb_imgs)
    bad("empty-file.vprs", b"", "truncated", "empty input")
    bad("truncated-header.vprs", good[:30], "truncated", "truncated")
    bad("truncated-record.vprs", good[:len(good) // 2], "truncated", "truncated")
    bad("no-end-record.vprs", good[:-24], "truncated", "without the end record")
    bad("bad-magic.vprs", b"\x89VPRDX\r\n" + good[8:], "format", "not a descriptor set")
    bad("newer-major.vprs", stream(orb, orb_imgs, version=(2, 0)), "version", "2.0 is newer than this program reads (1.1)")
    bad("bad-checksum.vprs", stream(orb, orb_imgs, crc_fix=False), "format", "checksum mismatch")
    bad("wrong-count.vprs", stream(orb, orb_imgs, end_count=7), "format", "end record counts 7 records")
    bad("trailing-data.vprs", good + b"\0", "format", "unexpected data after the end record")
    bad("unknown-tag.vprs", stream(orb, orb_imgs, extra_records=[record(b"NOTE", b"hi")]), "format",
        "unknown record tag 'NOTE'")
    # 40 bytes that declare a 4 GiB header: must fail without allocating it.
    bad("huge-header-length.vprs", (MAGIC + struct.pack("<HHI", 1, 0, 0xFFFFFFFF) + b"{}" * 12)[:40], "format",
        "exceeds the 64 MiB limit")
    js = json.dumps(orb, separators=(",", ":")).encode()
    huge = MAGIC + struct.pack("<HHI", 1, 0, len(js)) + js
    bad("huge-record-length.vprs", huge + b"IMG1" + struct.pack("<Q", 1 << 62) + b"\0" * 8, "truncated", "truncated")
    no_desc = {k: v for k, v in orb.items() if k != "descriptor"}
    bad("header-missing-descriptor.vprs", stream(no_desc, []), "format", "descriptor: missing")
    gap = header("brief", 256 + 32, base_bits=256, cues=[dict(kc, offset=260)])
    bad("cue-layout-gap.vprs", stream(gap, []), "format", "gap or overlap")
    pad_imgs = images(random.Random(1), akaze, [2])
    pad_imgs[0]["descriptors"][1] = pad_imgs[0]["descriptors"][1][:-1] + bytes([0x80])
    bad("padding-bit-set.vprs", stream(akaze, pad_imgs), "format", "padding bits")
    count_imgs = images(random.Random(2), orb, [2])
    payload = bytearray(image_payload(count_imgs[0]))
    name_len = struct.unpack_from("<I", payload, 8)[0]
    struct.pack_into("<I", payload, 12 + name_len + 8, 3)
    js = json.dumps(orb, separators=(",", ":")).encode()
    body = MAGIC + struct.pack("<HHI", 1, 0, len(js)) + js + record(b"IMG1", bytes(payload))
    bad("keypoint-count-mismatch.vprs", body + record(b"END!", struct.pack("<QI", 1, zlib.crc32(body))), "format",
        "3 keypoints need")
    nan_imgs = images(random.Random(3), orb, [1])
    nan_imgs[0]["keypoints"][0][4] = float("nan")
    bad("nan-response.vprs", stream(orb, nan_imgs), "format", "non-finite")
    bad("text-no-end.jsonl", text(orb, orb_imgs, end=False), "truncated", "without the end line")
    t = text(orb, orb_imgs).split(b"\n")
    t[1] = t[1].replace(b'"descriptors":["', b'"descriptors":["zz', 1)
    bad("text-bad-hex.jsonl", b"\n".join(t), "format", "not a hexadecimal digit")
    # Headers nested deeper than the JSON limit (formats/README.md, "JSON"): refused before parsing.
    too_deep = dict(orb, extractor={"descriptor": "orb", "deep": json.loads("[" * 200 + "]" * 200)})
    deep_message = "JSON nested deeper than"
    bad("header-too-deep.vprs", stream(too_deep, orb_imgs), "format", deep_message)
    bad("text-header-too-deep.jsonl", text(too_deep, orb_imgs), "format", deep_message)
    bad("text-newer-major.jsonl", text(orb, orb_imgs, version="2.0"), "version", "newer than this program reads")
    bad("text-not-a-set.jsonl", b'{"map": 0.5}\n', "format", "not a descriptor-set text preamble")
    if have_h5py:
        import numpy as np

        def bad_offsets(f):
            del f["images/keypoint_offset"]
            f["images/keypoint_offset"] = np.array([0, 5, 4, 8], dtype="<u8")

        def no_descriptors(f):
            del f["descriptors"]

        def wrong_bits(f):
            f.attrs["descriptor_bits"] = np.uint32(128)

        def newer(f):
            f.attrs["version_major"] = np.uint16(2)

        def too_deep_header(f):
            f.attrs["header"] = np.bytes_(json.dumps(too_deep, separators=(",", ":")).encode())

        for name, fn, kind, msg in [("h5-bad-offsets.h5", bad_offsets, "format", "keypoint_offset"),
                                    ("h5-header-too-deep.h5", too_deep_header, "format", deep_message),
                                    ("h5-no-descriptors.h5", no_descriptors, "format", "descriptors"),
                                    ("h5-wrong-bits-attribute.h5", wrong_bits, "format", "descriptor_bits"),
                                    ("h5-newer-major.h5", newer, "version", "newer than this program reads")]:
            hdf5(os.path.join(INVALID, name), orb, orb_imgs, mutate=fn)
            expected.append((name, kind, msg))
        with open(os.path.join(VALID, "orb256.h5"), "rb") as f:
            h5 = f.read()
        bad("h5-truncated.h5", h5[:len(h5) // 2], "format", "HDF5")
    else:
        # Keep the existing entries for the HDF5 files we cannot rewrite here.
        old = os.path.join(INVALID, "EXPECTED.tsv")
        if os.path.exists(old):
            for line in open(old):
                parts = line.rstrip("\n").split("\t")
                if len(parts) == 3 and parts[0].endswith(".h5"):
                    expected.append(tuple(parts))

    with open(os.path.join(INVALID, "EXPECTED.tsv"), "w") as out:
        out.write("# file\terror kind (truncated|version|format)\ta substring of the message\n")
        for row in sorted(expected):
            out.write("\t".join(row) + "\n")


if __name__ == "__main__":
    main()
