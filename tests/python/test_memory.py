# Zero copy, measured: reading a set of 1 million descriptors raises resident memory by no more than
# the file's size plus a small margin, and the numpy views of it add nothing.
import os
import subprocess
import sys
import textwrap

import numpy as np

import vpr

ROWS, IMAGES = 1_000_000, 1000
MARGIN = 4 << 20  # bytes: the image table, allocator slack, numpy's view objects


def test_reading_a_million_descriptors_costs_the_files_size(tmp_path):
    rng = np.random.default_rng(7)
    kp = np.zeros(ROWS, vpr.keypoint_dtype)
    kp["x"], kp["y"], kp["angle"] = 1, 2, -1
    s = vpr.DescriptorSet.from_arrays(rng.integers(0, 256, (ROWS, 32), dtype=np.uint8),
                                      np.arange(0, ROWS + 1, ROWS // IMAGES), [f"i{k}" for k in range(IMAGES)],
                                      keypoints=kp)
    path = tmp_path / "million.vprs"
    vpr.write(s, path)
    del s, kp
    size = path.stat().st_size
    # A fresh interpreter, so that nothing of this process's allocations is counted.
    probe = textwrap.dedent(f"""
        import numpy as np, vpr
        def rss():
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * {os.sysconf("SC_PAGE_SIZE")}
        before = rss()
        s = vpr.read({str(path)!r})
        d, k = s.descriptors, s.keypoints
        assert d.shape == ({ROWS}, 32) and np.shares_memory(d, s.descriptors) and np.shares_memory(d, s[3].descriptors)
        assert int(d[:, 0].astype(np.uint64).sum()) > 0 and float(k["x"].sum()) == {ROWS}
        print(rss() - before)
    """)
    r = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=os.environ)
    assert r.returncode == 0, r.stderr
    rise = int(r.stdout)
    print(f"file {size / 2**20:.1f} MiB, resident memory rise {rise / 2**20:.1f} MiB")
    assert rise <= size + MARGIN
