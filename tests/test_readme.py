"""The README's API example runs as printed (two cycles of the nominal gait)."""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_example_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) == 1
    assert len(blocks[0].strip().splitlines()) <= 10
    exec(compile(blocks[0], str(README), "exec"), {})
    printed = capsys.readouterr().out
    assert printed.count("s of flight") == 2, printed
    assert "1.00 m" in printed or "0.99 m" in printed or "1.01 m" in printed, printed
