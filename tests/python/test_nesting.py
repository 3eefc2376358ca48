# Deeply nested JSON through the Python door (docs/reliability.md, "Nesting"): refused past 128
# levels with vpr.FormatError naming the input, where 300 KB of '[' crashed the interpreter.
import json

import pytest

import vpr
from conftest import random_set

DEPTH = 150000  # 300 KB of brackets, under the ranking's 1 MiB line limit


def test_read_ranking_refuses_deep_metadata(tmp_path):
    path = tmp_path / "deep.tsv"
    path.write_text('#! {"descriptor": "orb", "deep": ' + "[" * DEPTH + "]" * DEPTH + "}\n"
                    "# query\trank\treference\tscore\nq.png\t0\tr.png\t1\n")
    with pytest.raises(vpr.FormatError, match=r"deep\.tsv: line 1: metadata: JSON nested deeper than 128 levels"):
        vpr.read_ranking(path)
    # 127 levels inside the metadata object are read.
    path.write_text('#! {"deep": ' + "[" * 127 + "]" * 127 + "}\n# query\trank\treference\tscore\nq.png\t0\tr.png\t1\n")
    r = vpr.read_ranking(path)
    assert len(r) == 1 and r.meta["deep"] == json.loads("[" * 127 + "]" * 127)


def test_read_refuses_a_deep_set_header():
    lines = vpr.write(random_set(), encoding="text").split(b"\n")
    assert lines[0].count(b'"extractor":{') == 1
    lines[0] = lines[0].replace(b'"extractor":{', b'"extractor":{"deep":' + b"[" * DEPTH + b"]" * DEPTH + b",")
    with pytest.raises(vpr.FormatError, match="line 1: JSON nested deeper than 129 levels"):
        vpr.read(b"\n".join(lines))


def test_from_arrays_refuses_a_deep_header():
    s = random_set()
    header = dict(s.header)
    deep = []
    for _ in range(200):  # deeper than our limit, within Python's json recursion limit
        deep = [deep]
    header["extractor"] = {"deep": deep}
    with pytest.raises(vpr.FormatError, match="Python value: JSON nested deeper than 128 levels"):
        vpr.DescriptorSet.from_arrays(s.descriptors, s.offsets, s.images["name"], keypoints=s.keypoints,
                                      widths=s.images["width"], heights=s.images["height"], header=header)
