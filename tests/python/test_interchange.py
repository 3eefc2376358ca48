# Files go both ways between Python and the tools: sets byte-identical after a round trip in every
# encoding, indexes saved on one side and queried on the other with the same ranking.
import json

import numpy as np
import pytest

import vpr
from conftest import data_lines, random_set, tool


@pytest.fixture(scope="module")
def tool_sets(tmp_path_factory, small_lists):
    """The first corridor queries and references, extracted by vpr-extract (200 keypoints)."""
    tmp_path = tmp_path_factory.mktemp("sets")
    out = {}
    for side, lst in small_lists.items():
        out[side] = tmp_path / f"{side}.vprs"
        tool("extract", "-q", "-n", 200, "--list", lst, "-o", out[side])
    return out


@pytest.mark.parametrize("encoding", ["stream", "h5", "text"])
def test_tool_set_reads_in_python_and_writes_back_byte_identical(tmp_path, tool_sets, small_lists, encoding):
    src = tmp_path / f"tool.{encoding}"
    tool("inspect", "-q", tool_sets["query"], "-o", src, "-O", encoding, "--no-history")
    s = vpr.read(src)
    assert len(s) == 6 and s.descriptor == "orb" and s.descriptors.shape[1] == 32
    assert vpr.write(s, encoding=encoding) == src.read_bytes()
    # Python's extraction of the same list is the tool's.
    mine = vpr.extract(list=small_lists["query"], max_features=200, threads=2)
    assert np.array_equal(mine.descriptors, s.descriptors) and np.array_equal(mine.keypoints, s.keypoints)
    assert list(mine.images["name"]) == list(s.images["name"])


@pytest.mark.parametrize("encoding", ["stream", "h5", "text"])
def test_python_set_reads_in_the_tools_byte_identical(tmp_path, encoding):
    s = vpr.augment(random_set(images=4), ["kc:9x9"], weight=3)
    mine = tmp_path / f"py.{encoding}"
    vpr.write(s, mine, encoding=encoding)
    tool("inspect", "-q", "--check", mine)
    back = tmp_path / f"back.{encoding}"
    tool("inspect", "-q", mine, "-o", back, "-O", encoding, "--no-history")
    assert back.read_bytes() == mine.read_bytes()
    summary = json.loads(tool("inspect", "--summary", "--json", mine).stdout)
    assert summary["images"] == 4 and summary["descriptors"] == s.size


@pytest.mark.parametrize("method", ["bf", "hbst"])
def test_index_saved_in_python_queried_by_vpr_query_and_the_reverse(tmp_path, tool_sets, method):
    ref, query = vpr.read(tool_sets["ref"]), vpr.read(tool_sets["query"])
    mine = vpr.Index(method).add(ref).train()
    mine.save(tmp_path / "py.vpri")
    # A threshold above the paper's 10% (few corridor neighbours match at 25 bits with 200 keypoints).
    theirs = tool("query", "-q", "--threshold", 60, "-i", tmp_path / "py.vpri", tool_sets["query"]).stdout
    ours = mine.query(query, threshold=60).to_tsv()
    assert data_lines(ours) == data_lines(theirs) and len(data_lines(ours)) > 12
    tool("index", "-q", "-m", method, tool_sets["ref"], "-o", tmp_path / "tool.vpri")
    loaded = vpr.Index.load(tmp_path / "tool.vpri")
    assert loaded.spec == mine.spec and loaded.names == mine.names
    assert data_lines(loaded.query(query, threshold=60).to_tsv()) == data_lines(theirs)
