# vpr.verify: a bf ranking of the corridor images (tests/data/corridor) re-scored as vpr-verify
# re-scores it (files or objects in memory, any thread count), with the same refusals.
import pytest

import vpr
from conftest import CORRIDOR, data_lines, tool

OPTIONS = ["--model", "homography", "--threshold", 40, "--min-inliers", 4, "--seed", 3]


@pytest.fixture(scope="module")
def corridor(tmp_path_factory):
    """ORB sets of the first 20 references and queries, a bf ranking of the top 5 (as tests/cli/verify.sh)."""
    w = tmp_path_factory.mktemp("verify")
    for side in ("ref", "query"):
        names = [line for line in (CORRIDOR / f"{side}.txt").read_text().splitlines()
                 if line and not line.startswith("#")][:20]
        tool("extract", "-q", "--list", "-", "-o", w / f"{side}.vprs", input="".join(n + "\n" for n in names),
             cwd=CORRIDOR)
    tool("index", "-q", "-m", "bf", w / "ref.vprs", "-o", w / "db.vpri")
    tool("query", "-q", "-i", w / "db.vpri", "--threshold", 40, "--top", 5, w / "query.vprs", "-o", w / "rank.tsv")
    return w


def test_verify_equals_vpr_verify(corridor):
    w = corridor
    expected = tool("verify", "-q", "--queries", w / "query.vprs", "--database", w / "ref.vprs", *OPTIONS,
                    w / "rank.tsv").stdout
    inputs = ((w / "rank.tsv", w / "query.vprs", w / "ref.vprs", 1),
              (vpr.read_ranking(w / "rank.tsv"), vpr.read(w / "query.vprs"), vpr.read(w / "ref.vprs"), 3))
    for ranking, queries, database, threads in inputs:
        v = vpr.verify(ranking, queries, database, model="homography", threshold=40, min_inliers=4, seed=3,
                       threads=threads)
        assert isinstance(v, vpr.Ranking)
        assert data_lines(v.to_tsv()) == data_lines(expected) and len(data_lines(expected)) >= 20
        assert v.meta["verify"]["min_inliers"] == 4 and v.meta["verify"]["model"] == "homography"
        assert v.meta["history"][-1]["program"] == "vpr.verify"
    kept = v[v["reference"] != "-"]
    assert len(kept) >= 5 and (kept["score"] == kept["matches"]).all() and (kept["matches"] >= 4).all()
    assert len(set(v["query"])) == 20


def test_verify_refuses_what_vpr_verify_refuses(corridor):
    w = corridor
    with pytest.raises(ValueError, match="--model: 'sim3' is not one of"):
        vpr.verify(w / "rank.tsv", w / "query.vprs", w / "ref.vprs", model="sim3")
    with pytest.raises(vpr.FormatError, match="query image 'query/0000000.jpg' is not in "):
        vpr.verify(w / "rank.tsv", w / "ref.vprs")  # the references as the only set
    ranking = vpr.read_ranking(w / "rank.tsv")
    ranking["reference"][0] = "ref/nope.jpg"
    with pytest.raises(vpr.FormatError, match="ranking: reference image 'ref/nope.jpg' is not in database"):
        vpr.verify(ranking, vpr.read(w / "query.vprs"), vpr.read(w / "ref.vprs"))
