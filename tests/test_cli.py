"""The ``pinhop`` command and ``python -m pinhop`` run and write their output."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from pinhop import load_acrobot
from pinhop.cli import PLANT_KEYS, main, plant_params
from pinhop.errors import ModelError
from pinhop.robot.model import AcrobotParams
from pinhop.sim.trajectory import Trajectory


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


@pytest.mark.parametrize("simulator", ["pinhop", "mujoco"])
def test_hop_runs_a_plant_that_is_not_the_model(tmp_path, capsys, gait_plan, gait_cache, simulator):
    """``--plant``: the plant's dynamics are simulated, in pinhop or MuJoCo (Newton's law for
    the whole robot holds on the log with the plant's masses, not the model's), the summary
    records both robots."""
    out = tmp_path / "out"
    argv = ["hop", "--cycles", "1", "--plant", "m2*1.02,I1=0.085", "--cache", str(gait_cache)]
    assert main([*argv, "--simulator", simulator, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "plan: " in printed and "cycle 1/1: " in printed
    for name in ("gait.html", "summary.json", "trajectory.npz", "fig10_gait_com.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    nominal = load_acrobot().params  # as read back from the shipped URDF
    assert summary["model"] == {k: getattr(nominal, k) for k in PLANT_KEYS}
    assert summary["plant"] == {**summary["model"], "m2": 1.02 * nominal.m2, "I1": 0.085}
    traj = Trajectory.load(out / "trajectory.npz")
    stance = np.flatnonzero(traj.phase == "stance")[::50]
    plant, model = load_acrobot(params=AcrobotParams(**summary["plant"])), load_acrobot()

    def newton_residual(robot):  # lam + m g - m a_com [N]
        worst = 0.0
        for k in stance:
            q, v, a = traj.q[k], traj.v[k], traj.a[k]
            a_com = robot.com_jacobian(q) @ a + robot.com_drift(q, v)
            weight = np.array([0.0, -robot.weight])
            worst = max(worst, np.abs(traj.lam[k] + weight - robot.total_mass * a_com).max())
        return worst

    assert newton_residual(plant) < 1e-8 * plant.weight
    assert newton_residual(model) > 1e-3 * model.weight


def test_plant_spec_absolute_and_relative():
    nominal = AcrobotParams()
    params = plant_params("m2*1.1, I1=0.1,c2 = 0.45", nominal)
    assert params == AcrobotParams(m2=1.1 * nominal.m2, I1=0.1, c2=0.45)
    assert plant_params("", nominal) == nominal


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        (
            "m3=1.0",
            r"--plant item 'm3=1.0': unknown parameter 'm3', expected NAME=VALUE or "
            r"NAME\*FACTOR with NAME one of m1, m2, l1, l2, c1, c2, I1, I2, torque_limit",
        ),
        ("m2", r"--plant item 'm2', expected NAME=VALUE or NAME\*FACTOR"),
        ("m2=heavy", r"--plant item 'm2=heavy': 'heavy' is not a finite number"),
        ("m2*nan", r"'nan' is not a finite number"),
        ("m2=1.1,m2*1.1", r"--plant item 'm2\*1.1': m2 given twice"),
        ("I2*-1", r"--plant 'I2\*-1': AcrobotParams.I2=-0.083.*, expected a finite value > 0"),
    ],
)
def test_bad_plant_spec_names_the_item_and_the_keys(spec, match):
    with pytest.raises(ModelError, match=match):
        plant_params(spec, AcrobotParams())


def test_bad_plant_on_the_command_line_is_a_short_error(capsys, tmp_path):
    assert main(["hop", "--plant", "mass=2", "--out", str(tmp_path)]) == 2
    error = capsys.readouterr().err
    assert error.startswith("pinhop: error: --plant item 'mass=2': unknown parameter 'mass'")
    assert "m1, m2, l1, l2, c1, c2, I1, I2" in error and len(error.splitlines()) == 1
    assert not any(tmp_path.iterdir())  # nothing planned, nothing written


def test_plan_saves_and_loads(tmp_path, capsys, gait_plan, gait_cache):
    path = tmp_path / "plan.json"
    assert main(["plan", "--cache", str(gait_cache), "--save", str(path)]) == 0
    assert path.is_file()
    capsys.readouterr()
    assert main(["plan", "--load", str(path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["command"]["step"] == 1.0
    assert printed["report"]["advance"] == pytest.approx(1.0, abs=1e-9)


def test_bad_command_is_a_short_error(capsys, gait_cache):
    """A command pinhop refuses is one line on stderr and exit code 2, not a traceback. (The
    planner's diagnosis of an infeasible command, e.g. --speed 100, is test_plan's: through the
    CLI it cost 2.5 min of CI for the same line.)"""
    code = main(["plan", "--step", "1.0", "--speed", "-0.3", "--cache", str(gait_cache)])
    assert code == 2
    error = capsys.readouterr().err
    assert error == (
        "pinhop: error: speed=-0.3, expected a finite speed of the sign of step=1.0 [m/s], "
        "or None\n"
    )
