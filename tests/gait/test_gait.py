"""The continuous gait in closed loop (issue 10's acceptance): the nominal command for 10
cycles on one ground with mu = 1 in every stance instant and at every impact, each cycle
meeting its plan; the family (other steps, hopping in place, backwards, mu = 0.6) and a plant
that is not the model, each for 10 cycles under the same physical checks."""

from __future__ import annotations

import numpy as np
import pytest
from shared import GAIT_CYCLES

from pinhop import AcrobotParams, load_acrobot
from pinhop.contact.laws import stance_dynamics
from pinhop.gait import run_gait
from pinhop.plan import GaitCommand, plan_gait
from pinhop.world import World

FAILURES = ("slip", "fall", "inconsistent_liftoff", "inconsistent_touchdown")


def assert_physical(result, mu: float, cycles: int = GAIT_CYCLES) -> None:
    """No slip, fall or inconsistent event; every stance instant (1 ms samples and events)
    inside the cone and above lam_min; every impulse inside the cone."""
    kinds = [e.kind for e in result.trajectory.events]
    assert not set(kinds) & set(FAILURES), kinds
    assert result.ended == "cycles" and len(result.cycles) == cycles
    lam_min = result.plan_report["lambda_min"]
    for c in result.cycles:
        assert c.outcome == "ok", c
        assert c.lambda_z_min >= lam_min - 1e-9, c.lambda_z_min
        assert c.friction_ratio_max <= mu, c.friction_ratio_max
        assert c.impulse[1] > 0 and abs(c.impulse[0]) <= mu * c.impulse[1], c.impulse


def test_nominal_gait_ten_cycles_on_mu_one(gait_result):
    assert gait_result.world.mu == 1.0
    assert_physical(gait_result, 1.0)


def test_nominal_command_advances_and_flies(gait_result):
    for c in gait_result.cycles:
        assert c.advance >= 0.98, c.advance
        assert c.speed >= 0.29, c.speed
        assert c.flight_time >= 0.3, c.flight_time


def test_each_cycle_meets_its_plan(gait_result):
    report = gait_result.plan_report
    for c in gait_result.cycles:
        assert abs(c.liftoff_direction_error) <= 0.5, c.liftoff_direction_error
        assert abs(c.momentum_error_relative) <= 0.02, c.momentum_error_relative
        assert max(abs(e) for e in c.touchdown_error) <= 0.5, c.touchdown_error
        assert abs(c.advance - report["advance"]) <= 0.02 * abs(report["advance"])


def test_summary_keys(gait_result):
    summary = gait_result.summary()
    assert summary["ended"]["how"] == "cycles"
    cycle = summary["cycles"][0]
    for key in (
        "advance",
        "flight_time",
        "impulse",
        "mu",
        "friction_ratio_max",
        "liftoff_direction",
        "liftoff_direction_plan",
        "liftoff_momentum",
        "liftoff_momentum_plan",
        "touchdown_posture",
        "touchdown_posture_plan",
        "peak_torque",
        "motor_energy",
        "misses",
    ):
        assert key in cycle, key
    labels = set(gait_result.sample_labels())
    assert labels == {"phase_b", "flight", "phase_a", "rest"}


@pytest.mark.parametrize(
    "command",
    [
        GaitCommand(step=0.5, speed=0.2),
        GaitCommand(step=2.0, speed=0.5),
        GaitCommand(step=0.0, speed=None),
        GaitCommand(step=-1.0, speed=-0.3),
    ],
    ids=["step-0.5", "step-2.0", "in-place", "backward-1.0"],
)
def test_family_runs_ten_cycles(gait_robot, gait_cache, command):
    plan = plan_gait(gait_robot, command, cache_dir=gait_cache)
    result = run_gait(gait_robot, plan, GAIT_CYCLES, world=World(mu=1.0))
    assert_physical(result, 1.0)
    for c in result.cycles:
        assert abs(c.advance - command.step) <= 0.02 * max(abs(command.step), 0.5), c.advance


def test_low_friction_gait(gait_robot, gait_cache):
    command = GaitCommand(step=0.5, speed=0.2, mu=0.6)
    plan = plan_gait(gait_robot, command, cache_dir=gait_cache)
    result = run_gait(gait_robot, plan, GAIT_CYCLES, world=World(mu=0.6))
    assert_physical(result, 0.6)
    assert min(c.advance for c in result.cycles) >= 0.3


def test_plant_is_not_the_model(gait_robot, gait_plan):
    """m2 + 5 % in the simulated robot; the controllers start on the nominal model, identify
    the plant in the first phase B and flight and re-plan the gait on it (tests/gait/
    test_gait_identify.py); the gait keeps its physical checks, its step and its time."""
    plant = load_acrobot(params=AcrobotParams(m2=1.05))
    result = run_gait(plant, gait_plan, GAIT_CYCLES, world=World(mu=1.0), model=gait_robot)
    assert_physical(result, 1.0)
    period = sum(gait_plan.durations.values())
    for c in result.cycles:
        assert c.advance >= 0.5 * gait_plan.command.step, c.advance
        assert c.t_end - c.t_start <= 1.1 * period, c.t_end - c.t_start
        assert not [m for m in c.misses if "failed" in m["what"]], c.misses


def test_bad_cycle_count(gait_robot, gait_plan):
    from pinhop.errors import PlanningError

    with pytest.raises(PlanningError, match="cycles=0"):
        run_gait(gait_robot, gait_plan, 0)


def test_cycle_records_hold_against_independent_formulas(gait_robot, gait_result):
    """Each cycle's records (issue 26, deliverable 4) against what they claim, computed apart:
    the peak |theta2dot| and |tau| over its samples; the smallest elbow and tip heights from the
    planar chain's closed form (foot + l1 e(theta1), + l2 e(theta1 + theta2)) on flat ground;
    lam_z's least and |lam_x|/lam_z's largest cover the force just before every tick, here
    by Pinocchio's KKT route (contact.laws.stance_dynamics) under the torque the last tick
    held, at every 10th tick of phase B and phase A."""
    p, traj = gait_robot.params, gait_result.trajectory
    for c in gait_result.cycles:
        inside = (traj.t >= c.t_start) & (traj.t <= c.t_end)
        q, v, tau = traj.q[inside], traj.v[inside], traj.tau[inside]
        assert c.peak_rate == pytest.approx(np.abs(v[:, 3]).max(), abs=0.0)
        assert c.peak_torque == pytest.approx(np.abs(tau).max(), abs=0.0)
        elbow = q[:, 1] + p.l1 * np.sin(q[:, 2])
        tip = elbow + p.l2 * np.sin(q[:, 2] + q[:, 3])
        assert c.elbow_clearance_min == pytest.approx(elbow.min(), abs=1e-12)
        assert c.tip_clearance_min == pytest.approx(tip.min(), abs=1e-12)
        index = np.flatnonzero(inside)
        stance = index[(traj.phase[index] == "stance") & (traj.phase[index - 1] == "stance")]
        stance = stance[(traj.t[stance] < c.t_liftoff) | (traj.t[stance] > c.t_touchdown)]
        for k in stance[::10]:
            lam = stance_dynamics(gait_robot, traj.q[k], traj.v[k], float(traj.tau[k - 1])).lam
            assert lam[1] >= c.lambda_z_min - 1e-9
            assert abs(lam[0]) / lam[1] <= c.friction_ratio_max + 1e-9
