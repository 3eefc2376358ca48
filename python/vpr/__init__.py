"""vpr: binary descriptors with cues for visual place recognition (docs/python.md).

The library of vpr-cues with numpy arrays in and out: descriptor sets in every encoding, extraction,
cue augmentation, every search method, the incremental protocol, ground truth and the metrics.
"""

import os

import numpy as np

from . import _vpr
from ._vpr import (
    DescriptorSet,
    FormatError,
    GroundTruth,
    TruncatedError,
    VersionError,
    __version__,
    keypoint_dtype,
)

__all__ = [
    "DescriptorSet", "FormatError", "GroundTruth", "Image", "Index", "Ranking", "TruncatedError",
    "VersionError", "augment", "build_shards", "evaluate", "extract", "ground_truth", "image_dtype",
    "incremental", "keypoint_dtype", "merge", "ranking_dtype", "read", "read_ranking", "verify", "write",
]

image_dtype = np.dtype([("id", "u8"), ("name", "O"), ("width", "u4"), ("height", "u4")])
ranking_dtype = np.dtype([("query", "O"), ("rank", "u8"), ("reference", "O"), ("score", "f8"),
                          ("matches", "u8"), ("seconds", "f8")])


# ------------------------------------------------------------------------------------------------
# Descriptor sets


class Image:
    """One image of a DescriptorSet: its record's fields and views of its rows (no copies)."""

    def __init__(self, set_, k, columns=None):
        ids, names, widths, heights = set_._image_columns() if columns is None else columns
        self.id, self.name, self.width, self.height = int(ids[k]), names[k], int(widths[k]), int(heights[k])
        off = set_.offsets
        rows = slice(int(off[k]), int(off[k + 1]))
        self.descriptors = set_.descriptors[rows]
        self.keypoints = set_.keypoints[rows]
        self.cue_values = set_.cue_values[rows]
        self.cue_bits = set_.cue_bits[rows]

    def __len__(self):
        return len(self.keypoints)

    def __repr__(self):
        return f"Image(id={self.id}, name={self.name!r}, {self.width}x{self.height}, {len(self)} descriptors)"


def _images(self):
    ids, names, widths, heights = self._image_columns()
    out = np.empty(len(names), image_dtype)
    out["id"], out["name"], out["width"], out["height"] = ids, names, widths, heights
    return out


def _getitem(self, k):
    n = len(self)
    if not -n <= k < n:
        raise IndexError(f"image {k} of a set of {n}")
    return Image(self, k % n if n else k)


def _iter(self):
    columns = self._image_columns()
    for k in range(len(self)):
        yield Image(self, k, columns)


def _repr(self):
    return f"<vpr.DescriptorSet {self.layout}: {len(self)} images, {self.size} descriptors>"


def _whole_numbers(values, arg, top):
    """`values` (a sequence or a 1-D array of integers, each in 0..top) as a uint64 array; TypeError for
    another type (floats, bools, strings), ValueError naming the first value out of range."""
    if isinstance(values, (str, bytes)):
        raise TypeError(f"from_arrays: {arg} must be a sequence of integers, not {type(values).__name__}")
    # A sequence that is no array is checked value by value: numpy would make [2**64 - 1, 0] float64.
    a = values if isinstance(values, np.ndarray) else np.array(list(values), dtype=object)
    if a.ndim != 1:
        raise ValueError(f"from_arrays: {arg} must be 1-D, not {a.ndim}-D")
    if a.dtype.kind == "O":
        for k, v in enumerate(a):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
                raise TypeError(f"from_arrays: {arg}[{k}] must be an integer, not {type(v).__name__}")
            if not 0 <= int(v) <= top:
                raise ValueError(f"from_arrays: {arg}[{k}] = {int(v)} is out of range (0..{top})")
        return np.array([int(v) for v in a], dtype=np.uint64)
    if a.dtype.kind not in "iu":
        raise TypeError(f"from_arrays: {arg} must hold integers, not {a.dtype}")
    bad = np.flatnonzero((a < 0) | (a > top)) if a.dtype.kind == "i" else np.flatnonzero(a > top)
    if bad.size:
        k = int(bad[0])
        raise ValueError(f"from_arrays: {arg}[{k}] = {int(a[k])} is out of range (0..{top})")
    return a.astype(np.uint64)


def _names(names, images, where="from_arrays"):
    """The image names: str each (TypeError naming the index otherwise), UTF-8-encodable; the rules
    of image names themselves (non-empty, no tab... unique) are the library's (vpr.FormatError)."""
    if names is None:
        return [str(k) for k in range(images)]
    if isinstance(names, (str, bytes)):
        raise TypeError(f"{where}: names must be a sequence of str, not one {type(names).__name__}")
    out = list(names)
    for k, n in enumerate(out):
        if not isinstance(n, str):
            raise TypeError(f"{where}: names[{k}] must be a str, not {type(n).__name__} ({n!r})")
        try:
            n.encode("utf-8")
        except UnicodeEncodeError as e:
            raise ValueError(f"{where}: names[{k}] {n!r} is not valid UTF-8 ({e.reason})") from None
    return out


def _reals(values, arg):
    """`values` as a numpy array of real numbers (float or integer dtype; TypeError otherwise)."""
    a = np.asarray(values)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"from_arrays: {arg} must hold real numbers, not {a.dtype}")
    return a


def _bytes_array(values, arg):
    """`values` as a C-contiguous uint8 array: exactly uint8 (TypeError otherwise; nothing is cast)."""
    a = np.asarray(values)
    if a.dtype != np.uint8:
        raise TypeError(f"from_arrays: {arg} must be a uint8 array, not {a.dtype}")
    return np.ascontiguousarray(a)


def from_arrays(descriptors, offsets=None, names=None, *, keypoints=None, ids=None, widths=None, heights=None,
                descriptor="custom", bits=None, header=None, cue_values=None, cue_bits=None):
    """A DescriptorSet from numpy arrays: descriptors (N, bytes) uint8 in file bit order, offsets
    (images + 1 integers: image k owns rows offsets[k]..offsets[k+1]; default: one image), names (one
    str per image), keypoints (a keypoint_dtype array, or (N, 2) x, y; default zeros). `header` (a dict
    as DescriptorSet.header) replaces descriptor= and bits=. The result is a copy, validated as a file
    is; nothing is cast that would change a value (TypeError for a wrong dtype, ValueError for a
    shape or a value out of range, vpr.FormatError for what a reader refuses)."""
    descriptors = _bytes_array(descriptors, "descriptors")
    if descriptors.ndim != 2:
        raise ValueError(f"from_arrays: descriptors must be 2-D (N, bytes), not {descriptors.ndim}-D")
    rows = descriptors.shape[0]
    offsets = _whole_numbers([0, rows] if offsets is None else offsets, "offsets", 2**64 - 1)
    images = len(offsets) - 1
    names = _names(names, images)
    if keypoints is None:
        kp = np.zeros(rows, keypoint_dtype)
        kp["angle"] = -1
    else:
        keypoints = np.asarray(keypoints)
        if keypoints.dtype == keypoint_dtype:
            kp = np.ascontiguousarray(keypoints)
        elif keypoints.ndim == 2 and keypoints.shape[1] == 2:
            keypoints = _reals(keypoints, "keypoints")
            kp = np.zeros(len(keypoints), keypoint_dtype)
            kp["angle"] = -1
            with np.errstate(over="ignore"):  # a value past float32 becomes inf, which validation refuses
                kp["x"], kp["y"] = keypoints[:, 0], keypoints[:, 1]
        else:
            raise ValueError("from_arrays: keypoints must be a vpr.keypoint_dtype array or (N, 2) x, y")
    if not isinstance(descriptor, str):
        raise TypeError(f"from_arrays: descriptor must be a str, not {type(descriptor).__name__}")
    if header is None:
        if bits is None:
            bits = 8 * descriptors.shape[1]
        elif isinstance(bits, bool) or not isinstance(bits, (int, np.integer)):
            raise TypeError(f"from_arrays: bits must be an integer, not {type(bits).__name__}")
        bits = int(bits)
        header = {"descriptor": {"type": descriptor, "bits": bits, "base_bits": bits}, "cues": [], "cue_bits": 0,
                  "cue_values": [], "extractor": {}, "history": []}
    channels = len(header.get("cue_values", []))
    if cue_values is None:
        cue_values = np.zeros((rows, channels), np.float32)
    else:
        with np.errstate(over="ignore"):
            cue_values = _reals(cue_values, "cue_values").astype(np.float32)
    cue_bytes = (int(header.get("cue_bits", 0)) + 7) // 8
    cue_bits = np.zeros((rows, cue_bytes), np.uint8) if cue_bits is None else _bytes_array(cue_bits, "cue_bits")
    zeros = np.zeros(images, np.uint64)
    return _vpr._from_arrays(header, descriptors, offsets, names, kp,
                             np.arange(images, dtype=np.uint64) if ids is None else _whole_numbers(ids, "ids", 2**64 - 1),
                             zeros if widths is None else _whole_numbers(widths, "widths", 2**32 - 1),
                             zeros if heights is None else _whole_numbers(heights, "heights", 2**32 - 1),
                             np.ascontiguousarray(cue_values, dtype=np.float32), cue_bits)


DescriptorSet.images = property(_images, doc="the images: a structured array (id, name, width, height)")
DescriptorSet.__getitem__ = _getitem
DescriptorSet.__iter__ = _iter
DescriptorSet.__repr__ = _repr
DescriptorSet.from_arrays = staticmethod(from_arrays)


def read(source):
    """A DescriptorSet from a path, bytes (or bytearray, memoryview) or a binary file object; the
    encoding (stream, HDF5, text) is detected."""
    if isinstance(source, (bytes, bytearray, memoryview)):
        return _vpr._read_bytes(bytes(source))
    if hasattr(source, "read"):
        return _vpr._read_bytes(source.read())
    return _vpr._read_path(os.fspath(source))


def write(set_, target=None, encoding="auto"):
    """Writes `set_` to a path, a binary file object, or (target None) returns its bytes. encoding:
    stream, h5, text or auto (a path's extension: .h5/.hdf5 HDF5, .jsonl text, else stream)."""
    if target is None or hasattr(target, "write"):
        data = _vpr._write_bytes(set_, encoding)
        if target is None:
            return data
        target.write(data)
        return None
    _vpr._write_path(set_, os.fspath(target), encoding)
    return None


def extract(images=(), descriptor="orb", max_features=1000, threads=0, detector="", names=None, list=None):
    """Detects and describes the images: paths (decoded as vpr-extract does; names as given), the
    images of an image list file (`list=`, as vpr-extract --list: names as written, paths relative to
    the list's folder) or 2-D uint8 numpy arrays (grey; names `names` or "0", "1", ...). Extractions
    run on `threads` threads (0 = every core) without the GIL."""
    if list is not None:
        if images or names is not None:
            raise ValueError("extract: give images or list=, not both")
        return _vpr._extract_paths([], os.fspath(list), descriptor, detector, max_features, threads)
    images = [i for i in images]
    if all(isinstance(i, np.ndarray) for i in images) and images:
        names = _names(names, len(images), "extract")
        if len(names) != len(images):
            raise ValueError("extract: names needs one name per image")
        arrays = [np.ascontiguousarray(i) for i in images]
        for a in arrays:
            if a.dtype != np.uint8:
                raise ValueError(f"extract: an image array must be uint8 (grey), not {a.dtype}")
        return _vpr._extract_arrays(arrays, names, descriptor, detector, max_features, threads)
    if any(isinstance(i, np.ndarray) for i in images):
        raise ValueError("extract: give paths or numpy arrays, not both")
    if names is not None:
        raise ValueError("extract: names= is for numpy images; a path is its image's name")
    return _vpr._extract_paths([os.fspath(i) for i in images], "", descriptor, detector, max_features, threads)


def augment(set_, cues=("kc:9x9",), weight=1, mode="append", out_of_range="error", threads=0):
    """The set with cues embedded (formats/cues.md), as vpr-augment --cue ... --weight --mode."""
    if isinstance(cues, str):
        cues = [cues]
    return _vpr._augment(set_, list(cues), weight, mode, out_of_range, threads)


# ------------------------------------------------------------------------------------------------
# Rankings and search


class Ranking(np.ndarray):
    """A ranking (formats/ranking.md) as a structured array of its TSV's columns (ranking_dtype), one
    row per data line (a query without hits: one row with reference '-'), and its metadata `meta`."""

    def __new__(cls, rows, meta):
        obj = np.asarray(rows, ranking_dtype).view(cls)
        obj.meta = dict(meta)
        return obj

    def __array_finalize__(self, obj):
        self.meta = getattr(obj, "meta", {})

    def to_tsv(self):
        """The ranking TSV, as vpr-query writes it."""
        return _vpr._ranking_tsv(self.meta, list(self["query"]), [int(r) for r in self["rank"]],
                                 list(self["reference"]), [float(s) for s in self["score"]],
                                 [int(m) for m in self["matches"]], [float(s) for s in self["seconds"]])

    def __reduce__(self):
        return (Ranking, (np.asarray(self).view(np.ndarray), self.meta))


def _ranking(columns):
    meta, query, rank, reference, score, matches, seconds = columns
    rows = np.empty(len(query), ranking_dtype)
    rows["query"], rows["rank"], rows["reference"] = query, rank, reference
    rows["score"], rows["matches"], rows["seconds"] = score, matches, seconds
    return Ranking(rows, meta)


def read_ranking(source):
    """A Ranking from a ranking TSV file (a path), as vpr-evaluate reads it."""
    return _ranking(_vpr._read_ranking(os.fspath(source)))


def _rank_args(top, threshold, threshold_ratio, score, threads, label):
    return _vpr._RankArgs(top, threshold, threshold_ratio, score, threads, label)


class Index:
    """A search index of any method (`bf`, `hbst:leaf=50`, ...; vpr-index --help lists them).
    add() sets (the first fixes the layout), train(), query(); save() writes an index file that
    vpr-query reads, Index.load() reads one that vpr-index wrote. Several Python threads may query
    one index at once."""

    def __init__(self, method="bf", seed=0):
        self._index = _vpr._Index(method, seed)

    @classmethod
    def load(cls, path):
        obj = cls.__new__(cls)
        obj._index = _vpr._Index.load(os.fspath(path))
        return obj

    def add(self, set_):
        self._index.add(set_)
        return self

    def train(self, threads=0):
        self._index.train(threads)
        return self

    def query(self, set_, top=0, threshold=None, threshold_ratio=0.1, score="", threads=0, label=""):
        """Ranks the indexed images for every image of `set_`, as vpr-query: the match threshold is
        `threshold` or threshold_from the ratio of the augmented length (the paper's 10%)."""
        return _ranking(self._index.query(set_, _rank_args(top, threshold, threshold_ratio, score, threads, label)))

    def save(self, path):
        self._index.save(os.fspath(path))

    def __len__(self):
        return len(self._index._image_names())

    spec = property(lambda self: self._index.spec)
    method = property(lambda self: self._index.method)
    params = property(lambda self: self._index.params)
    layout = property(lambda self: self._index.layout)
    scores = property(lambda self: self._index.scores)
    memory_bytes = property(lambda self: self._index.memory_bytes)
    stats = property(lambda self: self._index.stats)
    descriptors = property(lambda self: self._index.descriptors)
    names = property(lambda self: self._index._image_names())

    def __repr__(self):
        return f"<vpr.Index {self.spec}>"


def incremental(sequence, method="bf", every=1, min_gap=0, top=0, threshold=None, threshold_ratio=0.1, score="",
                threads=0, label="", seed=0):
    """The paper's incremental protocol (vpr-query --incremental): every `every`-th image is queried
    against the earlier ones at least `min_gap` positions before it, then added; the index is trained."""
    args = _rank_args(top, threshold, threshold_ratio, score, threads, label)
    return _ranking(_vpr._incremental(sequence, method, every, min_gap, args, seed))


def build_shards(inputs, prefix, shards, method="bf", only=None, seed=0, threads=0):
    """vpr-index --shards N -o PREFIX (or --shard I/N for each I of `only`): the indexes of the
    database's shards over the descriptor set files `inputs`, written to PREFIX-I-of-N.vpri, every
    file or none; returns their paths."""
    paths = [os.fspath(p) for p in ([inputs] if isinstance(inputs, (str, os.PathLike)) else inputs)]
    return _vpr._build_shards(paths, method, shards, os.fspath(prefix), None if only is None else list(only), seed,
                              threads)


# ------------------------------------------------------------------------------------------------
# Ground truth and metrics


def ground_truth(form, path, prefix="", suffix=None, views=5, every=10, min_gap=500, max_distance=10.0,
                 max_angle=0.314, frame_pattern="%06d.png", query_names="", reference_names="",
                 drop_out_of_range=False):
    """Ground truth from its TSV (form "tsv") or a native form, as vpr-groundtruth FORM INPUT reads it:
    oxford, paris, holidays, zubud, groups, pairs (with query_names/reference_names: indices), kitti-poses."""
    args = _vpr._GtArgs(prefix, suffix, views, every, min_gap, max_distance, max_angle, frame_pattern,
                        os.fspath(query_names), os.fspath(reference_names), drop_out_of_range)
    return _vpr._ground_truth(form, os.fspath(path), args)


_ground_truth = ground_truth


def _ranking_items(rankings):
    """(name, TSV text) of a Ranking, (path, None) of a file, read as the tools read it."""
    items = []
    for k, r in enumerate(rankings):
        if isinstance(r, Ranking):
            items.append((f"ranking{k}" if len(rankings) > 1 else "ranking", r.to_tsv()))
        else:
            items.append((os.fspath(r), None))
    return items


def merge(rankings, top=0):
    """vpr-merge: the rankings of every shard of a database (Rankings or ranking TSV paths, each shard
    once, in any order; vpr-query on the shard indexes of vpr-index --shards) merged into the Ranking
    of the whole database, with the same checks; `top` keeps the K best per query after merging."""
    return _ranking(_vpr._parse_ranking(_vpr._merge(_ranking_items(list(rankings)), int(top)), "merged"))


def verify(ranking, queries, database=None, model="fundamental", top=10, estimator="usac", threshold=None,
           threshold_ratio=0.1, ratio=0, with_cues=False, inlier_px=2.0, confidence=0.99, max_iterations=500,
           camera="", score="inliers", min_inliers=0, seed=0, threads=0, label=""):
    """vpr-verify: the `top` references of every query of `ranking` (a Ranking or a ranking TSV path)
    re-scored by geometric verification (mutual matches, a robust `model`), those with fewer than
    `min_inliers` inliers dropped, best verified score first; `queries` and `database` (default: the
    query set) are DescriptorSets or paths. The options are vpr-verify's (docs/vpr-verify.md);
    queries run on `threads` threads (0 = every core) without the GIL."""
    name, text = _ranking_items([ranking])[0]
    fspath = lambda s: s if isinstance(s, DescriptorSet) or s is None else os.fspath(s)
    args = _vpr._VerifyArgs(int(top), model, estimator, threshold, threshold_ratio, ratio, with_cues, inlier_px,
                            confidence, max_iterations, camera, score, int(min_inliers), int(seed), int(threads))
    return _ranking(_vpr._parse_ranking(_vpr._verify((name, text), fspath(queries), fspath(database), args, label),
                                        "verified"))


def evaluate(rankings, ground_truth, at=(1, 5, 10), ap_rule="oxford", format="json"):
    """vpr-evaluate's metrics JSON as a dict (formats/metrics.md): `rankings` is a Ranking, a ranking
    TSV path or a list of them; `ground_truth` a GroundTruth or a ground-truth TSV path. With
    format="table": the table of vpr-evaluate --format table, as a string."""
    if isinstance(rankings, (Ranking, str, os.PathLike)):
        rankings = [rankings]
    items = _ranking_items(rankings)
    gt = ground_truth if isinstance(ground_truth, GroundTruth) else _ground_truth("tsv", ground_truth)
    return _vpr._evaluate(items, gt, [int(n) for n in at], ap_rule, format)
