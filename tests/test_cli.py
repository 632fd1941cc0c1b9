"""The ``pinhop`` command and ``python -m pinhop`` run and write their output."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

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
    assert "plan: " in printed and "cycle 1/1: ok" in printed
    for name in ("gait.html", "summary.json", "trajectory.npz", "fig10_gait_com.png"):
        assert (out / name).is_file(), name


def test_plan_saves_and_loads(tmp_path, capsys, gait_plan, gait_cache):
    path = tmp_path / "plan.json"
    assert main(["plan", "--cache", str(gait_cache), "--save", str(path)]) == 0
    assert path.is_file()
    capsys.readouterr()
    assert main(["plan", "--load", str(path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["command"]["step"] == 1.0
    assert printed["report"]["advance"] == pytest.approx(1.0, abs=1e-9)


def test_infeasible_command_is_a_short_error(capsys, gait_cache):
    code = main(["plan", "--step", "1.0", "--speed", "100", "--cache", str(gait_cache)])
    assert code == 2
    error = capsys.readouterr().err
    assert error.startswith("pinhop: error: no gait cycle") and len(error.splitlines()) <= 2
