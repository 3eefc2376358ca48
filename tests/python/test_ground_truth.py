# vpr.ground_truth reads every native form as vpr-groundtruth does (the same TSV), on the bundled
# real ground truth where there is one (corridor pairs, KITTI 00 poses, Oxford 5k) and small
# generated files for the others.
import pytest

import vpr
from conftest import CORRIDOR, SRC, tool

GT = SRC / "tests" / "data" / "groundtruth"
GENERATED = {
    "groups": "img1.jpg 1\nimg2.jpg 1\nimg3.jpg 2\nimg4.jpg 2\nimg5.jpg 2\n",
    "holidays": "100000.jpg 0 100001.jpg 1 100002.jpg\n100100.jpg 0 100101.jpg\n",
    "zubud": "Query Object\nqimg0001.JPG object0001\nqimg0002.JPG object0002\n",
}


@pytest.mark.parametrize("form, path, options, cli", [
    ("pairs", CORRIDOR / "gt.txt", {}, []),
    ("pairs", CORRIDOR / "gt.txt", {"prefix": "x/", "suffix": ".png"}, ["--prefix", "x/", "--suffix", ".png"]),
    ("kitti-poses", GT / "kitti00" / "00.txt", {"every": 5, "min_gap": 50}, ["--every", 5, "--min-gap", 50]),
    ("oxford", GT / "oxford5k_gt", {}, []),
    ("groups", None, {}, []),
    ("holidays", None, {}, []),
    ("zubud", None, {"views": 2}, ["--views", 2]),
])
def test_every_form_reads_as_vpr_groundtruth(tmp_path, form, path, options, cli):
    if path is None:
        path = tmp_path / f"{form}.txt"
        path.write_text(GENERATED[form])
    gt = vpr.ground_truth(form, path, **options)
    theirs = tool("groundtruth", "-q", form, path, *cli).stdout
    assert gt.to_tsv() == theirs and gt.pairs > 0 and len(gt.queries) > 0
    assert vpr.ground_truth("tsv", _write(tmp_path / "gt.tsv", theirs)).to_tsv() == theirs


def test_pairs_with_index_lists(tmp_path):
    idx = _write(tmp_path / "idx.txt", "0 0 1\n1 1 2\n2 2\n")
    gt = vpr.ground_truth("pairs", idx, query_names=CORRIDOR / "query.txt", reference_names=CORRIDOR / "ref.txt")
    theirs = tool("groundtruth", "-q", "pairs", idx, "--query-names", CORRIDOR / "query.txt",
                  "--reference-names", CORRIDOR / "ref.txt").stdout
    assert gt.to_tsv() == theirs and gt.labels("query/0000001.jpg") == {"ref/0000001.jpg": "good",
                                                                          "ref/0000002.jpg": "good"}
    with pytest.raises(vpr.FormatError, match="line 1"):
        vpr.ground_truth("pairs", _write(tmp_path / "bad.txt", "0 999\n"), query_names=CORRIDOR / "query.txt",
                         reference_names=CORRIDOR / "ref.txt")
    with pytest.raises(ValueError, match="form"):
        vpr.ground_truth("nosuch", idx)


def _write(path, text):
    path.write_text(text)
    return path
