# DescriptorSet: views without copies, from_arrays, read/write in every encoding (paths, bytes, file
# objects), per-image views, and the exceptions of every error class.
import io

import numpy as np
import pytest

import vpr
from conftest import random_set

ENCODINGS = ["stream", "h5", "text"]


def test_views_share_the_sets_memory_and_are_read_only():
    s = random_set()
    a, b = s.descriptors, s.descriptors
    assert a.shape == (15, 32) and a.dtype == np.uint8
    assert np.shares_memory(a, b) and a.ctypes.data == b.ctypes.data  # one buffer, not a copy per access
    assert not a.flags.writeable and not s.keypoints.flags.writeable
    with pytest.raises(ValueError):
        a[0, 0] = 1
    assert s[1].descriptors.ctypes.data == a.ctypes.data + 5 * 32  # image views are slices of it
    del s, b
    assert a.sum() > 0  # the view keeps the set alive


def test_from_arrays_keeps_what_it_is_given():
    s = random_set(images=4, per_image=3)
    assert len(s) == 4 and s.size == 12 and list(s.offsets) == [0, 3, 6, 9, 12]
    assert list(s.images["name"]) == ["img0.png", "img1.png", "img2.png", "img3.png"]
    assert s.header["descriptor"] == {"type": "orb", "bits": 256, "base_bits": 256}
    image = s[2]
    assert (image.id, image.name, image.width, image.height, len(image)) == (2, "img2.png", 100, 80, 3)
    assert np.array_equal(image.keypoints, s.keypoints[6:9])
    copy = vpr.DescriptorSet.from_arrays(s.descriptors, s.offsets, s.images["name"], keypoints=s.keypoints,
                                         widths=s.images["width"], heights=s.images["height"], header=s.header)
    assert copy == s
    assert [im.name for im in s] == list(s.images["name"])


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_write_read_every_encoding_paths_bytes_files(tmp_path, encoding):
    s = random_set()
    path = tmp_path / f"set.{encoding}"
    vpr.write(s, path, encoding=encoding)
    data = vpr.write(s, encoding=encoding)
    assert path.read_bytes() == data
    assert vpr.read(path) == s and vpr.read(data) == s and vpr.read(io.BytesIO(data)) == s
    sink = io.BytesIO()
    vpr.write(s, sink, encoding=encoding)
    assert sink.getvalue() == data


def test_auto_encoding_follows_the_extension(tmp_path):
    s = random_set()
    for name, magic in [("a.h5", b"\x89HDF"), ("a.jsonl", b"{"), ("a.vprs", None)]:
        vpr.write(s, tmp_path / name)
        head = (tmp_path / name).read_bytes()[:4]
        assert head.startswith(magic) if magic else head == vpr.write(s)[:4]


def test_format_errors():
    with pytest.raises(vpr.FormatError, match="not a descriptor set"):
        vpr.read(b"garbage that is no set")
    data = vpr.write(random_set())
    with pytest.raises(vpr.TruncatedError, match="truncated"):
        vpr.read(data[: len(data) // 2])
    assert issubclass(vpr.TruncatedError, vpr.FormatError) and issubclass(vpr.VersionError, vpr.FormatError)
    bad = np.zeros((1, 2), np.uint8)
    bad[0, 1] = 0x80  # a padding bit of a 9-bit descriptor
    with pytest.raises(vpr.FormatError, match="padding"):
        vpr.DescriptorSet.from_arrays(bad, bits=9)
    q = random_set(bits=512)
    index = vpr.Index("bf").add(random_set())
    with pytest.raises(vpr.FormatError, match="layout"):
        index.query(q)


def test_io_errors(tmp_path):
    with pytest.raises(OSError, match="no-such-file"):
        vpr.read(tmp_path / "no-such-file.vprs")
    with pytest.raises(OSError):
        vpr.write(random_set(), tmp_path / "no-such-folder" / "a.vprs")
    with pytest.raises(OSError):
        vpr.Index.load(tmp_path / "no-such-index.vpri")


def test_value_errors():
    s = random_set()
    with pytest.raises(ValueError, match="nosuch"):
        vpr.Index("nosuch")
    with pytest.raises(ValueError, match="leaf"):
        vpr.Index("hbst:leaf=-3")
    with pytest.raises(ValueError):
        vpr.augment(s, ["kc:0x9"])
    with pytest.raises(ValueError):
        vpr.write(s, encoding="nosuch")
    with pytest.raises(ValueError, match="offsets"):
        vpr.DescriptorSet.from_arrays(s.descriptors, [0, 3], ["a"])
    with pytest.raises(ValueError, match="ratio"):
        vpr.Index("bf").add(s).query(s, threshold_ratio=2)
    with pytest.raises(ValueError, match="empty"):
        vpr.Index("bf").memory_bytes
    with pytest.raises(ValueError):
        vpr.extract([np.zeros((4, 4, 3), np.uint8)])
    assert not issubclass(vpr.FormatError, ValueError)  # the classes stay apart


def test_augment_appends_the_cue():
    s = random_set()
    a = vpr.augment(s, ["kc:9x9"], weight=2)
    assert a.descriptor_bits == 256 + 2 * 16 and a.header["cues"][0]["spec"].startswith("kc:9x9")
    assert np.array_equal(a.descriptors[:, :32], s.descriptors)  # the base descriptor is kept
    assert len(a) == len(s) and s.descriptor_bits == 256  # the input is left alone
