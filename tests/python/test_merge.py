# vpr.merge: the rankings of vpr-query on every shard of vpr-index --shards, merged as vpr-merge
# merges them (files or Rankings), with the same refusals.
import pytest

import vpr
from conftest import data_lines, random_set, tool


@pytest.fixture(scope="module")
def shards(tmp_path_factory):
    """A random database of 12 images in 3 shards, the queries (4 of its images), the shards' rankings."""
    w = tmp_path_factory.mktemp("shards")
    db, queries = w / "db.vprs", w / "q.vprs"
    vpr.write(random_set(images=12, per_image=8, seed=3), db)
    vpr.write(random_set(images=4, per_image=8, seed=3), queries)  # the first 4 images again
    tool("index", "-q", "-m", "bf", "--shards", 3, db, "-o", w / "db")
    paths = []
    for i in range(3):
        paths.append(w / f"r{i}.tsv")
        tool("query", "-q", "-t", 1, "-i", w / f"db-{i}-of-3.vpri", queries, "--threshold", 100, "-o", paths[-1])
    return w, paths


def test_merge_equals_vpr_merge_for_files_and_rankings(shards):
    w, paths = shards
    expected = tool("merge", "-q", *reversed(paths), "--top", 5).stdout
    for given in (paths[::-1], [vpr.read_ranking(p) for p in paths]):
        merged = vpr.merge(given, top=5)
        assert isinstance(merged, vpr.Ranking)
        assert data_lines(merged.to_tsv()) == data_lines(expected)
        assert merged.meta["merged"]["shards"] == 3 and merged.meta["top"] == 5
        assert merged.meta["history"][-1]["program"] == "vpr.merge"
    assert len(merged) > 4  # every query found something in some shard


def test_merge_refuses_shards_that_do_not_belong_together(shards):
    w, paths = shards
    with pytest.raises(vpr.FormatError, match="shard 2 of 3 is missing"):
        vpr.merge(paths[:2])
    other = vpr.read_ranking(paths[1])
    other.meta["top"] = 5
    with pytest.raises(vpr.FormatError, match="ranking1: top 5 differs from"):
        vpr.merge([paths[0], other, paths[2]])
    other = vpr.read_ranking(paths[1])
    other.meta["shard"]["content"] = "0badcafe"
    with pytest.raises(vpr.FormatError, match=r"\(shards of different databases or shard counts\)"):
        vpr.merge([paths[0], other, paths[2]])
