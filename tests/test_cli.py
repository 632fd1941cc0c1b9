"""The ``pinhop`` command and ``python -m pinhop`` run and write their output."""

from __future__ import annotations

import subprocess
import sys

from pinhop.cli import main


def test_demo_writes_plot_and_prints_events(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    assert "touchdown" in printed and "fall" in printed
    assert (tmp_path / "demo_com.png").stat().st_size > 10_000
    assert (tmp_path / "demo.html").stat().st_size > 100_000  # meshcat's viewer is inlined


def test_python_dash_m_runs(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "pinhop", "demo", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "demo_com.png").is_file()


def test_hop_writes_the_gait_outputs(tmp_path, capsys, gait_plan, gait_cache):
    out = tmp_path / "out"
    code = main(["hop", "--cycles", "1", "--cache", str(gait_cache), "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "plan: cached" in printed and "cycle 1/1: ok" in printed
    for name in ("gait.html", "summary.json", "trajectory.npz", "fig10_gait_com.png"):
        assert (out / name).is_file(), name
