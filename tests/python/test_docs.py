# Every example of docs/python.md runs (from the source folder, in order, sharing their variables);
# the demo example runs in test_corridor.py, which checks its table against the tools'.
import re

from conftest import SRC


def test_every_example_of_docs_python_md_runs(monkeypatch, capsys):
    text = (SRC / "docs" / "python.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 8
    monkeypatch.chdir(SRC)
    scope = {}
    ran = 0
    for k, block in enumerate(blocks):
        if block.startswith("# demo"):
            continue
        exec(compile(block, f"docs/python.md block {k}", "exec"), scope)
        ran += 1
    out = capsys.readouterr().out
    assert ran == len(blocks) - 1 and "vpr.DescriptorSet orb" in out and "not a descriptor set" in out
