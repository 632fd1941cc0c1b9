"""The gait family's quantities (pinhop.plan.family) on two planned cycles, held to physics, and
its figure and example script (the sweep itself is not run here)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from pinhop.contact.laws import touchdown_impact
from pinhop.errors import PlanningError
from pinhop.plan import GaitCommand
from pinhop.plan.family import family_figure, family_point
from pinhop.plan.starts import shipped_seeds
from pinhop.viz.figures import save_figure

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "gait_family.py"


@pytest.fixture(scope="module")
def short_step():
    """The shipped seed of 0.5 m at 0.2 m/s (a solved cycle: no planning here)."""
    [seed] = [s for s in shipped_seeds() if s.command == GaitCommand(step=0.5, speed=0.2)]
    return seed


def _signed_work(robot, plan, samples=20001):
    """int tau theta2dot dt over the cycle on a dense grid (the rest does no work)."""
    work = 0.0
    for name in ("B", "F", "A"):
        t = np.linspace(0.0, plan.durations[name], samples)
        x = plan.state(name, t)
        work += np.trapezoid(np.asarray(plan.torque(name, t)) * x[:, 3], t)
    return work


@pytest.mark.parametrize("which", ["nominal", "short"])
def test_family_point_against_physics(gait_robot, gait_plan, short_step, which):
    """The cycle starts and ends at rest in x_eq, so the motor's net work is what the
    touchdown impact dissipates (to the collocation's accuracy, 0.25 % measured); the motor
    energy int |tau theta2dot| is at least that and agrees with a dense quadrature; the
    friction margin is inside the physical cone and no larger than the impulse's."""
    plan = gait_plan if which == "nominal" else short_step
    point = family_point(plan)
    q, v = plan.touchdown_state()
    impact = touchdown_impact(gait_robot, q, v, plan.command.mu)
    m = gait_robot.mass_matrix(q)
    loss = 0.5 * v @ m @ v - 0.5 * impact.v_plus @ m @ impact.v_plus
    assert _signed_work(gait_robot, plan) == pytest.approx(loss, rel=1e-2)
    assert point.energy >= loss
    dense = 0.0
    for name in ("B", "F", "A"):
        t = np.linspace(0.0, plan.durations[name], 20001)
        power = np.abs(np.asarray(plan.torque(name, t)) * plan.state(name, t)[:, 3])
        dense += np.trapezoid(power, t)
        assert point.peak_power >= power.max() * (1 - 1e-3)
    assert point.energy == pytest.approx(dense, rel=1e-3)
    assert point.energy_per_metre == pytest.approx(point.energy / plan.command.step)
    assert point.cycle_time == pytest.approx(sum(plan.durations.values()))
    assert point.flight_time == plan.durations["F"]
    assert abs(plan.tau_hold) <= point.peak_torque <= plan.command.torque_budget * 80.0 + 1e-6
    impulse_ratio = abs(impact.impulse[0]) / impact.impulse[1]
    assert 0.0 < point.friction_margin <= 1.0 - impulse_ratio / plan.command.mu + 1e-12


def test_family_figure_and_errors(gait_robot, gait_plan, short_step, tmp_path):
    points = [family_point(gait_plan), family_point(short_step)]
    path = save_figure(family_figure(points, infeasible=[(3.5, 0.5)]), tmp_path / "f.png")
    assert path.stat().st_size > 20_000
    with pytest.raises(PlanningError, match="points=\\[\\]"):
        family_figure([])
    with pytest.raises(PlanningError, match="per_interval=1"):
        family_point(gait_plan, per_interval=1)


def test_family_example_writes_figure_and_json(tmp_path, gait_plan, gait_cache):
    spec = importlib.util.spec_from_file_location("gait_family_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "out"
    argv = ["--out", str(out), "--steps", "1", "--speeds", "0.3", "--cache", str(gait_cache)]
    summary = module.main(argv)
    assert [p["step"] for p in summary["planned"]] == [1.0] and summary["infeasible"] == []
    assert (out / "gait_family.png").stat().st_size > 20_000
    assert json.loads((out / "gait_family.json").read_text()) == summary
