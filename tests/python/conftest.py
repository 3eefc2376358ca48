# Shared by the pytest files of the Python module (registered with ctest by python/CMakeLists.txt,
# which sets VPR_BIN, VPR_SRC and PYTHONPATH). Tools run from VPR_BIN; data from tests/data.
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

BIN = Path(os.environ["VPR_BIN"])
SRC = Path(os.environ["VPR_SRC"])
CORRIDOR = SRC / "tests" / "data" / "corridor"


def tool(name, *args, **kwargs):
    """Runs the tool vpr-NAME with ARGS; its completed process (stdout as text) or a failure with its stderr."""
    r = subprocess.run([str(BIN / f"vpr-{name}"), *map(str, args)], capture_output=True, text=True, **kwargs)
    assert r.returncode == 0, f"vpr-{name} {' '.join(map(str, args))} failed ({r.returncode}): {r.stderr}"
    return r


def data_lines(tsv):
    """A ranking's data lines without the seconds column (the only field that differs between runs)."""
    return [line.rsplit("\t", 1)[0] for line in tsv.splitlines() if line and not line.startswith("#")]


def random_set(images=3, per_image=5, bits=256, seed=1):
    import vpr
    rng = np.random.default_rng(seed)
    rows = images * per_image
    kp = np.zeros(rows, vpr.keypoint_dtype)
    kp["x"], kp["y"] = rng.uniform(0, 100, rows), rng.uniform(0, 80, rows)
    kp["size"], kp["angle"], kp["response"] = 31, rng.uniform(0, 360, rows), rng.uniform(0, 1, rows)
    return vpr.DescriptorSet.from_arrays(
        rng.integers(0, 256, (rows, bits // 8), dtype=np.uint8), np.arange(0, rows + 1, per_image),
        [f"img{k}.png" for k in range(images)], keypoints=kp, widths=[100] * images, heights=[80] * images,
        descriptor="orb")


@pytest.fixture(scope="module")
def small_lists(tmp_path_factory):
    """Image lists of the first 6 corridor queries and references (named by their absolute paths)."""
    tmp_path = tmp_path_factory.mktemp("lists")
    out = {}
    for side in ("query", "ref"):
        names = [line for line in (CORRIDOR / f"{side}.txt").read_text().splitlines()
                 if line and not line.startswith("#")][:6]
        lst = tmp_path / f"{side}.txt"
        lst.write_text("".join(f"{CORRIDOR / n}\n" for n in names))
        out[side] = lst
    return out
