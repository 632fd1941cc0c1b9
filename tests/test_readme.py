"""The README's API example runs as printed (two cycles of the nominal gait), and CI runs the
README's test command word for word."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"


def test_ci_runs_the_readme_test_command():
    quick_start = re.search(r"## Quick start\n\n```bash\n(.*?)```", README.read_text(), re.S)
    assert quick_start is not None, "README has no Quick start bash block"
    commands = quick_start.group(1).strip().splitlines()
    assert len(commands) == 2, commands
    ci_lines = (REPO / ".ci" / "run").read_text().strip().splitlines()
    assert ci_lines[-1] == commands[1]
    for check in ("python3 -m ruff check .", "python3 -m ruff format --check ."):
        assert check in commands[1], (check, commands[1])


def test_readme_example_runs(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)
    assert len(blocks) == 1
    assert len(blocks[0].strip().splitlines()) <= 10
    exec(compile(blocks[0], str(README), "exec"), {})
    printed = capsys.readouterr().out
    assert printed.count("s of flight") == 2, printed
    assert "1.00 m" in printed or "0.99 m" in printed or "1.01 m" in printed, printed
