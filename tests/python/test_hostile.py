# The Python door under hostile input (docs/reliability.md): from_arrays casts nothing and refuses
# what the readers refuse, Index.add adds all of a set or none, and Ranking.to_tsv writes only what
# read_ranking reads back (a property over seeded random rankings).
import itertools
import json
import math
import random

import numpy as np
import pytest

import vpr
from conftest import data_lines, random_set


def arrays(images=2, per_image=2, **kw):
    """from_arrays' arguments for a small valid set; `kw` replaces some."""
    rows = images * per_image
    args = dict(descriptors=np.zeros((rows, 4), np.uint8), offsets=list(range(0, rows + 1, per_image)),
                names=[f"im{k}.png" for k in range(images)])
    args.update(kw)
    return args


def test_a_valid_set_is_accepted_with_every_integer_and_real_dtype():
    for dtype in (np.int8, np.uint16, np.int64, np.uint64, ">i4"):
        s = vpr.DescriptorSet.from_arrays(**arrays(offsets=np.array([0, 2, 4], dtype), ids=np.array([9, 3], dtype),
                                                   widths=np.array([5, 6], dtype)))
        assert list(s.offsets) == [0, 2, 4] and list(s.images["id"]) == [9, 3] and list(s.images["width"]) == [5, 6]
    big = vpr.DescriptorSet.from_arrays(**arrays(ids=[2**64 - 1, 0], widths=[2**32 - 1, 0]))
    assert list(big.images["id"]) == [2**64 - 1, 0] and big.images["width"][0] == 2**32 - 1
    strided = np.zeros((8, 4), np.uint8)
    strided[::2] = 7
    s = vpr.DescriptorSet.from_arrays(**arrays(descriptors=strided[::2]))  # not contiguous: copied as it is
    assert s.descriptors.flags.c_contiguous and (s.descriptors == 7).all()
    kp = vpr.DescriptorSet.from_arrays(**arrays(keypoints=np.arange(8).reshape(4, 2)))  # integer x, y
    assert list(kp.keypoints["y"]) == [1, 3, 5, 7]


# (changed arguments, exception, text of the message): nothing is cast that would change a value.
REFUSED = [
    (dict(descriptors=np.full((4, 4), 300, np.int64)), TypeError, "descriptors must be a uint8 array, not int64"),
    (dict(descriptors=np.zeros((4, 4), np.float32)), TypeError, "descriptors must be a uint8 array"),
    (dict(descriptors=np.zeros((4, 4), bool)), TypeError, "descriptors must be a uint8 array, not bool"),
    (dict(descriptors=[[0, 0, 0, 0]] * 4), TypeError, "descriptors must be a uint8 array"),
    (dict(descriptors=np.zeros(16, np.uint8)), ValueError, "descriptors must be 2-D"),
    (dict(offsets=np.array([0, 1.7, 4])), TypeError, "offsets must hold integers, not float64"),
    (dict(offsets=[0, 2.0, 4]), TypeError, "offsets[1] must be an integer, not float"),
    (dict(offsets=[0, True, 4]), TypeError, "offsets[1] must be an integer, not bool"),
    (dict(offsets=np.array([0, -2, 4])), ValueError, "offsets[1] = -2 is out of range"),
    (dict(offsets=[0, 3, 2, 4], names=["a", "b", "c"]), ValueError, "offsets must not decrease (offsets[2] = 2"),
    (dict(offsets=[0, 2, 5]), ValueError, "offsets must run from 0 to the row count (4)"),
    (dict(offsets=[[0, 2, 4]]), ValueError, "offsets must be 1-D"),
    (dict(names=[None, "b"]), TypeError, "names[0] must be a str, not NoneType"),
    (dict(names=["a", b"b.png"]), TypeError, "names[1] must be a str, not bytes (b'b.png')"),
    (dict(names="ab"), TypeError, "names must be a sequence of str"),
    (dict(names=["a", "\udc80"]), ValueError, "names[1] '\\udc80' is not valid UTF-8"),
    (dict(names=["a", ""]), vpr.FormatError, "names[1]: image name '' is empty"),
    (dict(names=["a\tb", "c"]), vpr.FormatError, "names[0]: image name 'a\\tb' contains a tab"),
    (dict(names=["a", "x" * 4097]), vpr.FormatError, "names[1]"),
    (dict(names=["a", "a"]), vpr.FormatError, "names[1]: image name 'a' was already used (from_arrays: names[0])"),
    (dict(names=["a"]), ValueError, "offsets must have one entry per image plus one (2)"),
    (dict(ids=[4, 4]), vpr.FormatError, "ids[1] = 4 is used by ids[0]"),
    (dict(ids=[-1, 0]), ValueError, "ids[0] = -1 is out of range"),
    (dict(ids=[2**64, 0]), ValueError, "ids[0] = 18446744073709551616 is out of range"),
    (dict(ids=[0.0, 1.0]), TypeError, "ids[0] must be an integer, not float"),
    (dict(ids=[0]), ValueError, "ids needs one entry per name (2)"),
    (dict(widths=[2**32, 1]), ValueError, "widths[0] = 4294967296 is out of range (0..4294967295)"),
    (dict(heights=np.array([1.5, 2])), TypeError, "heights must hold integers, not float64"),
    (dict(bits=31.5), TypeError, "bits must be an integer, not float"),
    (dict(descriptor=None), TypeError, "descriptor must be a str"),
    (dict(keypoints=np.array([["a", "b"]] * 4)), TypeError, "keypoints must hold real numbers"),
    (dict(keypoints=np.array([[1e300, 0]] * 4)), vpr.FormatError, "keypoints[0]: non-finite value"),
    (dict(keypoints=np.zeros((3, 2))), ValueError, "descriptors must be (3, 4) uint8 for 3 keypoints"),
    (dict(cue_values=np.zeros((4, 1))), ValueError, "cue_values must be (4, 0)"),
    (dict(cue_bits=np.zeros((4, 1), np.int16)), TypeError, "cue_bits must be a uint8 array, not int16"),
]


@pytest.mark.parametrize("changed, error, text", REFUSED, ids=[f"{k}:{e.__name__}" for k, (_, e, _) in
                                                              enumerate(REFUSED)])
def test_from_arrays_refuses_instead_of_casting(changed, error, text):
    with pytest.raises(error) as e:
        vpr.DescriptorSet.from_arrays(**arrays(**changed))
    assert text in str(e.value) and str(e.value).startswith("from_arrays: ")


@pytest.mark.parametrize("names, error, text", [
    ([None], TypeError, "extract: names[0] must be a str, not NoneType"),
    ([b"a.png"], TypeError, "extract: names[0] must be a str, not bytes"),
    ([""], vpr.FormatError, "extract: names[0]: image name '' is empty"),
])
def test_extract_names_are_checked_as_from_arrays_checks_them(names, error, text):
    with pytest.raises(error) as e:
        vpr.extract([np.zeros((64, 64), np.uint8)], names=names)
    assert text in str(e.value)
    with pytest.raises(vpr.FormatError, match=r"names\[1\]: image name 'a' was already used"):
        vpr.extract([np.zeros((64, 64), np.uint8)] * 2, names=["a", "a"])


def test_what_from_arrays_accepts_the_readers_accept(tmp_path):
    s = vpr.DescriptorSet.from_arrays(**arrays(names=["é ü.png", "-"], ids=[5, 2**63]))
    for encoding in ("stream", "h5", "text"):
        assert vpr.read(vpr.write(s, encoding=encoding)) == s
    vpr.Index("bf").add(s)  # the readers that rely on names take them


def renamed(s, names):
    return vpr.DescriptorSet.from_arrays(s.descriptors, s.offsets, names, keypoints=s.keypoints, header=s.header)


@pytest.mark.parametrize("method", ["bf", "hbst", "lsh", "mih", "bow"])
def test_an_add_that_fails_changes_nothing(method):
    a, b = random_set(images=3, seed=1), random_set(images=3, seed=2)
    index = vpr.Index(method).add(a)
    before = (index.names, index.descriptors, index.memory_bytes)
    # The third image's name is the first set's: refused after two images that would fit.
    with pytest.raises(vpr.FormatError, match=r"image 2 of the added set \(index image 5\): image name 'img1.png' "
                                              r"was already used \(image 1 of the added set \(index image 1\)\)"):
        index.add(renamed(b, ["new0.png", "new1.png", "img1.png"]))
    assert (index.names, index.descriptors, index.memory_bytes) == before
    with pytest.raises(vpr.FormatError, match="layout"):
        index.add(random_set(bits=512))
    assert (index.names, index.descriptors) == before[:2]
    # The names the failed add checked are free again; the index answers as one that never saw it.
    index.add(renamed(b, ["new0.png", "new1.png", "new2.png"])).train()
    fresh = vpr.Index(method).add(a).add(renamed(b, ["new0.png", "new1.png", "new2.png"])).train()
    assert index.names == fresh.names
    assert data_lines(index.query(a).to_tsv()) == data_lines(fresh.query(a).to_tsv())


def test_a_first_add_that_fails_leaves_the_index_empty_and_a_loaded_index_keeps_its_names(tmp_path):
    index = vpr.Index("bf")
    with pytest.raises(vpr.FormatError, match="was already used"):
        index.add(renamed(random_set(images=3), ["x", "y", "x"]))
    with pytest.raises(ValueError, match="the index is empty"):
        index.descriptors
    index.add(random_set(bits=512))  # the failed set fixed no layout
    assert index.layout["descriptor"]["bits"] == 512
    vpr.Index("bf").add(random_set()).save(tmp_path / "i.vpri")
    loaded = vpr.Index.load(tmp_path / "i.vpri")
    with pytest.raises(vpr.FormatError, match=r"image name 'img2.png' was already used \(index image 2\)"):
        loaded.add(renamed(random_set(seed=3), ["a", "b", "img2.png"]))
    assert len(loaded) == 3


# ---- Ranking.to_tsv: a writer never writes what its reader refuses --------------------------------

ODD_NAMES = ["q", "é.png", "with space", "-", "a,b", "'quoted'", "x" * 4096, "#comment", "", "tab\there",
             "cr\rhere", "nul\0here", "x" * 4097]
ODD_SCORES = [0.0, -0.0, 1.0, -3.5, 1e-310, 5e-324, 1.7976931348623157e308, 0.1, 12345678.9, float("nan"),
              float("inf"), -float("inf")]
ODD_SECONDS = [0.0, 0.25, 1e-9, 3e5, float("nan"), -1.0, float("inf")]


def random_ranking(rng):
    """A ranking as read_ranking gives it (queries contiguous, rank order, one '-' row for no hits), then
    perhaps spoilt: an odd name or value, a rank or reference twice, a query's rows apart."""
    rows = []
    queries = rng.sample(range(50), rng.randint(0, 4))
    for q in queries:
        qname = rng.choice(ODD_NAMES) if rng.random() < 0.15 else f"query{q}.png"
        seconds = rng.choice(ODD_SECONDS) if rng.random() < 0.15 else rng.random()
        refs = rng.sample(range(100), rng.randint(0, 4))
        if not refs:
            rows.append((qname, 0, "-", float("nan"), 0, seconds))
        rank = rng.choice([0, 0, 3])
        for r in refs:
            ref = rng.choice(ODD_NAMES) if rng.random() < 0.1 else f"ref{r}.png"
            score = rng.choice(ODD_SCORES) if rng.random() < 0.2 else rng.uniform(-1, 100)
            rows.append((qname, rank, ref, score, rng.randint(0, 2**64 - 1), seconds))
            rank += rng.choice([1, 1, 2])  # gaps are allowed (formats/ranking.md sec. 2)
    spoil = rng.random()
    if rows and spoil < 0.05:
        rows.append(rows[0])  # a rank and reference twice, or the first query apart
    elif len(rows) > 1 and spoil < 0.1:
        rows.insert(0, rows.pop())
    meta = {"label": rng.choice(["", "ORB+kc BF", "ü", 'quote"d']), "seed": rng.randint(0, 9)}
    return vpr.Ranking(rows, meta)


def naive_tsv(r):
    """The TSV a writer that checks nothing would write (Python's shortest float forms)."""
    out = ["#! " + json.dumps(r.meta), "# query\trank\treference\tscore\tmatches\tseconds"]
    for q, rank, ref, score, matches, seconds in r.tolist():
        out.append("\t".join([q, "0", "-", "", "", repr(seconds)] if ref == "-" else
                             [q, str(rank), ref, repr(score), str(matches), repr(seconds)]))
    return "\n".join(out) + "\n"


def same(a, b):
    """Equal rankings: the same rows, a query's rows in rank order (readers sort by rank)."""
    def key(r):
        rows = [(q, rank, ref, None if ref == "-" else score, matches, seconds)
                for q, rank, ref, score, matches, seconds in r.tolist()]
        groups = [list(g) for _, g in itertools.groupby(rows, key=lambda row: row[0])]
        return [sorted(g, key=lambda row: row[1]) for g in groups]
    return key(a) == key(b) and a.meta == b.meta


def test_to_tsv_writes_only_what_read_ranking_reads_back(tmp_path):
    rng = random.Random(20240530)
    path = tmp_path / "r.tsv"
    accepted = refused = 0
    for k in range(400):
        r = random_ranking(rng)
        try:
            text = r.to_tsv()
        except vpr.FormatError as e:
            assert str(e).startswith("ranking"), e
            refused += 1
            # What the writer refuses, the reader refuses too, or reads as something else (a query
            # named '#...' is a comment; a '-' row beside hits is dropped).
            path.write_text(naive_tsv(r), encoding="utf-8", errors="surrogatepass", newline="")
            try:
                back = vpr.read_ranking(path)
            except vpr.FormatError:
                continue
            assert not same(back, r), f"ranking {k}: to_tsv refused what read_ranking reads back: {r.tolist()}"
            continue
        accepted += 1
        path.write_text(text, encoding="utf-8", newline="")
        back = vpr.read_ranking(path)
        assert same(back, r), f"ranking {k}: {r.tolist()} read back as {back.tolist()}"
        assert all(math.copysign(1, a) == math.copysign(1, b) for a, b in zip(back["score"], r["score"])
                   if not math.isnan(a))  # -0.0 stays -0.0
    assert accepted > 150 and refused > 50  # both sides of the property are exercised


@pytest.mark.parametrize("row, text", [
    (("q", 0, "r", float("nan"), 1, 0.5), "ranking: query 'q': reference 'r': score nan is not a finite number"),
    (("q", 0, "r", float("inf"), 1, 0.5), "score inf is not a finite number"),
    (("q", 0, "a\tb", 1.0, 1, 0.5), "reference name 'a\\tb' contains a tab"),
    (("a\tb", 0, "r", 1.0, 1, 0.5), "query name 'a\\tb' contains a tab"),
    (("", 0, "r", 1.0, 1, 0.5), "query name '' is empty"),
    (("#q", 0, "r", 1.0, 1, 0.5), "a query name starting with '#' reads as a comment"),
    (("q", 0, "r", 1.0, 1, float("nan")), "seconds nan is not a non-negative number"),
    (("q", 0, "r", 1.0, 1, -1.0), "seconds -1 is not a non-negative number"),
])
def test_to_tsv_names_what_it_refuses(row, text):
    with pytest.raises(vpr.FormatError) as e:
        vpr.Ranking([row], {}).to_tsv()
    assert text in str(e.value)


def test_to_tsv_refuses_rows_the_format_cannot_hold():
    rows = [("q", 0, "a", 1.0, 1, 0.5), ("p", 0, "a", 1.0, 1, 0.5), ("q", 1, "b", 1.0, 1, 0.5)]
    with pytest.raises(vpr.FormatError, match="rows of a query must be contiguous"):
        vpr.Ranking(rows, {}).to_tsv()
    with pytest.raises(vpr.FormatError, match="rank 0 given twice"):
        vpr.Ranking([rows[0], ("q", 0, "b", 1.0, 1, 0.5)], {}).to_tsv()
    with pytest.raises(vpr.FormatError, match="reference 'a' ranked twice"):
        vpr.Ranking([rows[0], ("q", 1, "a", 1.0, 1, 0.5)], {}).to_tsv()
    with pytest.raises(vpr.FormatError, match="seconds differ between its rows"):
        vpr.Ranking([rows[0], ("q", 1, "b", 1.0, 1, 0.7)], {}).to_tsv()
    with pytest.raises(vpr.FormatError, match="one row with reference '-', and no other"):
        vpr.Ranking([rows[0], ("q", 0, "-", float("nan"), 0, 0.5)], {}).to_tsv()
    with pytest.raises(vpr.FormatError, match="a line holds at most 1048576"):
        vpr.Ranking([rows[0]], {"label": "x" * (1 << 20)}).to_tsv()


def test_a_number_below_the_smallest_double_reads_as_0(tmp_path):
    path = tmp_path / "r.tsv"
    path.write_text("# query\trank\treference\tscore\n" "q\t0\ta\t1e-400\n" "q\t1\tb\t-1e-400\n")
    assert list(vpr.read_ranking(path)["score"]) == [0.0, 0.0]
    path.write_text("# query\trank\treference\tscore\n" "q\t0\ta\t1e400\n")
    with pytest.raises(vpr.FormatError, match="score '1e400' is not a finite number"):
        vpr.read_ranking(path)
