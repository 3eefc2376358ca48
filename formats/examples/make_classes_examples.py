#!/usr/bin/env python3
"""Writes the classes.json examples (formats/classes.md) into classes/valid and classes/invalid,
with classes/invalid/EXPECTED.tsv naming the error each invalid one must give. Standard library only;
run from anywhere: python3 formats/examples/make_classes_examples.py"""
import copy
import json
import os

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "classes")

BASE = {
    "format": "vpr-classes", "version": "1.0", "classes": 4,
    "names": ["grey_0", "grey_1", "hue_0", "hue_1"],
    "labeller": "builtin",
    "parameters": {"classes": 4, "sigma": 2.0, "chroma_threshold": 15.0, "texture_sigma": 3.0,
                   "texture_threshold": 4.0, "grey_levels": 1, "hue_sectors": 1, "texture_bins": 2},
    "pattern": "labels/{dir}/{stem}.png", "cue": "label:4,map=labels/{dir}/{stem}.png",
    "images": 2,
    "skipped": [{"name": "query/bad.jpg", "error": "query/bad.jpg: not a readable image (unknown format or corrupt data)"}],
    "history": [{"program": "vpr-segment", "version": "0.1.0",
                 "argv": ["vpr-segment", "--classes", "4", "-o", "labels", "query/a.jpg", "query/b.jpg",
                          "query/bad.jpg", "--skip-unreadable"],
                 "time": "2026-12-18T18:30:00Z"}],
}


def write(path, doc):
    with open(os.path.join(HERE, path), "w") as f:
        f.write(json.dumps(doc, indent=2, sort_keys=True) + "\n")


def main():
    os.makedirs(os.path.join(HERE, "valid"), exist_ok=True)
    os.makedirs(os.path.join(HERE, "invalid"), exist_ok=True)
    write("valid/builtin.json", BASE)
    d = copy.deepcopy(BASE)
    del d["history"]
    d["skipped"] = []
    d["images"] = 3
    write("valid/no-history.json", d)
    d = copy.deepcopy(BASE)
    d["version"] = "1.3"
    d["future_key"] = {"x": 1}
    write("valid/future-minor.json", d)
    d = copy.deepcopy(BASE)
    d["labeller"] = "onnx"
    d["parameters"] = {"model": "seg.onnx", "classes": 4, "mean": [0, 0, 0], "scale": 1.0, "swap_rb": False,
                       "resize": "nearest", "input_size": "image"}
    write("valid/onnx.json", d)

    bad = []

    def invalid(name, kind, msg, mutate):
        d = copy.deepcopy(BASE)
        mutate(d)
        write("invalid/" + name, d)
        bad.append((name, kind, msg))

    invalid("names-count.json", "format", "names: 3 names for 4 classes", lambda d: d["names"].pop())
    invalid("classes-range.json", "format", "classes: 1 is not in 2..256",
            lambda d: d.update(classes=1, names=["a"], cue="label:1,map=labels/{dir}/{stem}.png"))
    invalid("cue-mismatch.json", "format", "cue: 'label:5,map=labels/{dir}/{stem}.png' is not",
            lambda d: d.update(cue="label:5,map=labels/{dir}/{stem}.png"))
    invalid("pattern.json", "format", "pattern: 'labels/{stem}.png' is not DIR/{dir}/{stem}.png",
            lambda d: d.update(pattern="labels/{stem}.png"))
    invalid("no-images.json", "format", "images: 0", lambda d: d.update(images=0))
    invalid("newer-major.json", "version", "format version 2.0", lambda d: d.update(version="2.0"))
    invalid("no-format.json", "format", "format: missing", lambda d: d.pop("format"))
    invalid("skipped-entry.json", "format", "skipped[0].error: missing", lambda d: d["skipped"][0].pop("error"))
    invalid("history-argv.json", "format", "history[0].argv[1]: expected a string",
            lambda d: d["history"][0]["argv"].__setitem__(1, 4))
    invalid("too-deep.json", "format", "JSON nested deeper than 128 levels",
            lambda d: d.update(deep=json.loads("[" * 200 + "]" * 200)))
    with open(os.path.join(HERE, "invalid/not-json.json"), "w") as f:
        f.write('{"format": "vpr-classes",\n')
    bad.append(("not-json.json", "format", "not a JSON document"))
    with open(os.path.join(HERE, "invalid/EXPECTED.tsv"), "w") as f:
        f.write("# file\terror kind (version|format)\ta substring of the message\n")
        for b in bad:
            f.write("\t".join(b) + "\n")


if __name__ == "__main__":
    main()
