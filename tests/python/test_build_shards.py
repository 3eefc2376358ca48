# vpr.build_shards: vpr-index --shards from Python, the same files vpr-index writes, all or none.
import pytest

import vpr
from conftest import random_set, tool


def test_build_shards_writes_the_blocks_vpr_index_writes(tmp_path):
    db = tmp_path / "db.vprs"
    full = random_set(images=7, per_image=6, seed=4)
    vpr.write(full, db)
    files = vpr.build_shards(db, tmp_path / "py", 3, method="lsh", seed=9)
    assert files == [str(tmp_path / f"py-{i}-of-3.vpri") for i in range(3)]
    tool("index", "-q", "-m", "lsh", "--seed", 9, "--shards", 3, db, "-o", tmp_path / "cli")
    names = []
    for i in range(3):
        mine, theirs = vpr.Index.load(files[i]), vpr.Index.load(tmp_path / f"cli-{i}-of-3.vpri")
        assert mine.names == theirs.names and mine.spec == theirs.spec and mine.params["seed"] == 9
        assert mine.stats == theirs.stats
        names += mine.names
    assert names == list(full.images["name"])
    assert vpr.build_shards([db], tmp_path / "one", 3, only=[1]) == [str(tmp_path / "one-1-of-3.vpri")]


def test_build_shards_refuses_bad_counts_and_leaves_no_file(tmp_path):
    db = tmp_path / "db.vprs"
    vpr.write(random_set(images=3), db)
    for shards, only, match in ((0, None, "shard count must be in 1"), (2, [2], "numbered 0 to 1"), (2, [], "at least")):
        with pytest.raises(ValueError, match=match):
            vpr.build_shards(db, tmp_path / "x", shards, only=only)
    with pytest.raises(vpr.FormatError, match="already used"):  # names unique across the inputs
        vpr.build_shards([db, db], tmp_path / "x", 2)
    assert list(tmp_path.iterdir()) == [db]
