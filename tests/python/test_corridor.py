# On Corridor (tests/data/corridor, 100 keypoints per image to stay fast): Python's augmentation,
# rankings (bf, hbst, the incremental protocol) and metrics equal the tools'; several Python
# threads query one index at once; docs/python.md's demo example gives the tools' demo table.
import re
import threading

import numpy as np
import pytest

import vpr
from conftest import CORRIDOR, SRC, data_lines, tool

N = 100  # keypoints per image (the demo: 1000)
METHODS = ["bf", "hbst"]
LAMBDAS = [0, 16]


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """The demo pipeline (Makefile.examples `demo`) run by the tools, with -n N."""
    d = tmp_path_factory.mktemp("demo")
    for side in ("query", "ref"):
        tool("extract", "-q", "-n", N, "--list", CORRIDOR / f"{side}.txt", "-o", d / f"{side}.vprs")
        for lam in LAMBDAS:
            tool("augment", "-q", "--cue", f"kc:9x9,weight={lam}", d / f"{side}.vprs", "-o", d / f"{side}.kc{lam}.vprs")
    rankings = []
    for lam in LAMBDAS:
        for m in METHODS:
            tool("index", "-q", "-m", m, d / f"ref.kc{lam}.vprs", "-o", d / f"ref.kc{lam}.{m}.vpri")
            rk = d / f"rank.kc{lam}.{m}.tsv"
            tool("query", "-q", "-i", d / f"ref.kc{lam}.{m}.vpri", "--label", f"orb.kc{lam} {m}", "-o", rk,
                 d / f"query.kc{lam}.vprs")
            rankings.append(rk)
    tool("groundtruth", "-q", "pairs", CORRIDOR / "gt.txt", "-o", d / "gt.tsv")
    tool("evaluate", "-q", "-g", d / "gt.tsv", *rankings, "-o", d / "metrics.json")
    table = tool("evaluate", "-q", "-g", d / "gt.tsv", *rankings, "--format", "table").stdout
    return d, rankings, table


@pytest.fixture(scope="module")
def sets(demo):
    d = demo[0]
    return {side: vpr.read(d / f"{side}.vprs") for side in ("query", "ref")}


@pytest.mark.parametrize("lam", LAMBDAS)
def test_augment_equals_vpr_augment(demo, sets, lam):
    d = demo[0]
    for side in ("query", "ref"):
        mine = vpr.augment(sets[side], ["kc:9x9"], weight=lam, threads=2)
        theirs = vpr.read(d / f"{side}.kc{lam}.vprs")
        assert np.array_equal(mine.descriptors, theirs.descriptors)
        assert mine.header["cues"] == theirs.header["cues"]


@pytest.mark.parametrize("method", METHODS)
def test_rankings_and_metrics_equal_the_tools(demo, sets, method):
    d, rankings, _ = demo
    import json
    lam = 16
    q = vpr.augment(sets["query"], ["kc:9x9"], weight=lam)
    r = vpr.augment(sets["ref"], ["kc:9x9"], weight=lam)
    ranking = vpr.Index(method).add(r).train().query(q, label=f"orb.kc{lam} {method}")
    theirs = (d / f"rank.kc{lam}.{method}.tsv").read_text()
    assert data_lines(ranking.to_tsv()) == data_lines(theirs)
    assert len(np.unique(ranking["query"])) == len(q) == 111
    gt = vpr.ground_truth("pairs", CORRIDOR / "gt.txt")
    assert gt.to_tsv() == (d / "gt.tsv").read_text()
    metrics = vpr.evaluate(ranking, gt)
    tool_doc = json.loads((d / "metrics.json").read_text())
    k = rankings.index(d / f"rank.kc{lam}.{method}.tsv")
    mine, theirs = metrics["rankings"][0], dict(tool_doc["rankings"][k])
    assert mine.pop("ranking") == "ranking" and theirs.pop("ranking") == str(rankings[k])
    for x in (mine, theirs):  # the run's timing and its history differ, nothing else
        x.pop("mean_seconds_per_image"), x.pop("provenance")
    assert mine == theirs and 0.1 < mine["map"] <= 1
    # From the files, the whole document is vpr-evaluate's but for the run's provenance.
    doc = vpr.evaluate(rankings, str(d / "gt.tsv"))
    for x in (doc, tool_doc):
        x.pop("provenance")
    assert doc == tool_doc


def test_incremental_equals_vpr_query_incremental(demo, sets, tmp_path):
    d = demo[0]
    theirs = tool("query", "-q", "--incremental", "-m", "hbst", "--every", 2, "--min-gap", 3, d / "ref.vprs").stdout
    mine = vpr.incremental(sets["ref"], method="hbst", every=2, min_gap=3)
    assert data_lines(mine.to_tsv()) == data_lines(theirs)
    assert mine.meta["protocol"] == "incremental"


def test_threads_query_one_index_at_once(sets):
    index = vpr.Index("hbst").add(sets["ref"]).train()
    expected = data_lines(index.query(sets["query"], threads=1).to_tsv())
    results, errors = [None] * 4, []

    def work(k):
        try:
            results[k] = data_lines(index.query(sets["query"], threads=1).to_tsv())
        except Exception as e:  # reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and all(r == expected for r in results)


def test_docs_demo_example_gives_the_tools_table(demo, capsys, monkeypatch):
    """The demo example of docs/python.md (its max_features lowered to N) prints the tools' table."""
    text = (SRC / "docs" / "python.md").read_text()
    block = next(b for b in re.findall(r"```python\n(.*?)```", text, re.S) if "demo" in b.splitlines()[0])
    assert "max_features=1000" in block
    monkeypatch.chdir(SRC)
    exec(compile(block.replace("max_features=1000", f"max_features={N}"), "docs/python.md", "exec"), {})
    def untimed(table):  # the last column is the seconds per image
        return [line.rsplit(None, 1)[0] for line in table.strip().splitlines()]

    out = capsys.readouterr().out
    assert untimed(out) == untimed(demo[2]) and len(untimed(out)) >= 5


def _watch(call):
    """Runs call() (one library call) on a thread while this one keeps running Python: the longest
    pause this thread saw (about the call's whole time if the call held the GIL), the call's time,
    and the most threads the process had meanwhile (/proc/self/task)."""
    import os
    import time
    done = threading.Event()
    times = {}

    def run():
        start = time.perf_counter()
        call()
        times["call"] = time.perf_counter() - start
        done.set()

    base = len(os.listdir("/proc/self/task"))
    t = threading.Thread(target=run)
    last, gap, most = time.perf_counter(), 0.0, 0
    t.start()
    while not done.is_set():
        most = max(most, len(os.listdir("/proc/self/task")))
        now = time.perf_counter()
        gap, last = max(gap, now - last), now
    t.join()
    return gap, times["call"], most - base - 1


def _tiled(s, k):
    """The set's images k times over (names made unique), for a longer call."""
    # uint64 throughout: numpy makes int64 with uint64 float64, which from_arrays refuses for offsets.
    off = np.concatenate([np.zeros(1, np.uint64)] + [s.offsets[1:] + i * s.size for i in range(k)])
    images = s.images
    return vpr.DescriptorSet.from_arrays(np.tile(s.descriptors, (k, 1)), off,
                                         [f"{n}#{i}" for i in range(k) for n in images["name"]],
                                         keypoints=np.tile(s.keypoints, k), widths=np.tile(images["width"], k),
                                         heights=np.tile(images["height"], k), header=s.header)


@pytest.mark.parametrize("what", ["query", "augment", "extract", "evaluate"])
def test_the_gil_is_released_and_threads_are_honoured(sets, demo, what):
    index = vpr.Index("bf").add(sets["ref"])
    images = [str(CORRIDOR / f"ref/{k:07d}.jpg") for k in range(111)]
    rankings = [str(r) for r in demo[1]]
    inputs = {  # the input of one call at f times the work
        "query": lambda f: _tiled(sets["query"], 16 * f),
        "augment": lambda f: _tiled(sets["ref"], 24 * f),
        "extract": lambda f: images * 2 * f,
        "evaluate": lambda f: rankings * 40 * f,
    }
    calls = {
        "query": lambda x: index.query(x, threads=3),
        "augment": lambda x: vpr.augment(x, ["kc:9x9"], weight=16, threads=3),
        "extract": lambda x: vpr.extract(x, max_features=300, threads=3),
        "evaluate": lambda x: vpr.evaluate(x, str(demo[0] / "gt.tsv")),
    }
    # A held GIL pauses this thread for about the call's whole time, so the call must last long
    # enough to tell: the work is doubled until it takes 0.1 s (a fast machine), at most 16 times.
    for f in (1, 2, 4, 8, 16):
        x = inputs[what](f)
        gap, seconds, extra = _watch(lambda: calls[what](x))
        if seconds > 0.1:
            break
    assert seconds > 0.1, f"{what}: {seconds:.3f} s at 16 times the work, too short to tell"
    assert gap < 0.5 * seconds, f"{what}: paused {gap:.3f} s of {seconds:.3f} s"
    if what != "evaluate":  # evaluation runs on the calling thread
        assert extra >= 2, f"{what}: {extra} worker threads for threads=3"
