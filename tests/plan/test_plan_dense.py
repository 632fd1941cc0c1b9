"""Plans keep their promises between the knots (issue 25): every plan of the family's grid and
every re-plan passes its dense check at 64 points per interval (twice the planner's density,
so the test does not check the planner's own grid); the unrefined optimum breaks it, so the
check can fail; a plan that cannot be made to pass is refused."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.plan import (
    TOLERANCES,
    GaitCommand,
    InfeasibleCommandError,
    PlanSettings,
    check_plan,
    plan_gait,
)
from pinhop.plan.dense import Launch, Placement
from pinhop.plan.replan import FlightReplanner, PhaseAReplanner
from pinhop.plan.solve import solve_cycle
from pinhop.plan.starts import guess_from

# the family's grid where a plan exists (benchmarks/dense_plans.py): 0.5 m at 0.3 and 0.5 m/s,
# 1.0 m at 0.5 m/s and 3.0 m at 0.2, 0.3 and 0.5 m/s have no cycle (the elastic solve: the
# clearance binds); 2.5 m at 0.3 m/s is refused (lam_z 0.18 N under lam_min between the knots,
# and the refinement's re-solves do not converge)
GRID = [
    (0.5, 0.2),
    (1.0, 0.2),
    (1.5, 0.2),
    (2.0, 0.2),
    (2.5, 0.2),
    (1.0, 0.3),
    (1.5, 0.3),
    (2.0, 0.3),
    (1.5, 0.5),
    (2.0, 0.5),
    (2.5, 0.5),
    (0.0, None),
    (-0.7, -0.25),
    (0.8, 0.25),
]


@pytest.fixture(scope="module")
def grid_plans(gait_robot, gait_cache):
    return {
        (step, speed): plan_gait(
            gait_robot, GaitCommand(step=step, speed=speed), cache_dir=gait_cache
        )
        for step, speed in GRID
    }


def test_every_plan_of_the_grid_passes_its_dense_check(gait_robot, grid_plans):
    broken = {}
    for command, plan in grid_plans.items():
        dense = check_plan(plan, 64)
        assert plan.margins is not None, command
        if dense.violations():
            broken[command] = {g: getattr(dense, g) for g in dense.violations()}
    assert broken == {}


def test_the_unrefined_optimum_breaks_between_the_knots(gait_robot, grid_plans):
    """1.5 m at 0.5 m/s: the optimum of the problem without the extra points, solved from the
    refined plan, leaves |lam_x| over the cone between the knots (0.67 N measured); the
    refined plan turned points on and costs little more."""
    refined = grid_plans[(1.5, 0.5)]
    settings = refined.settings
    plain, solution = solve_cycle(
        gait_robot, refined.command, settings, guess_from(refined, settings)
    )
    assert solution.success
    dense = check_plan(plain, 64)
    assert dense.friction < -10 * TOLERANCES["friction"], dense
    assert sum(refined.solver["extra_points"].values()) > 0
    assert plain.cost <= refined.cost <= 1.01 * plain.cost


def test_a_plan_that_cannot_pass_is_refused(gait_robot):
    """No refinement allowed: the plan found breaks its constraints between the knots and is
    refused with the short error that names them."""
    command = GaitCommand(step=1.5, speed=0.5)
    with pytest.raises(InfeasibleCommandError) as info:
        plan_gait(gait_robot, command, PlanSettings(refinements=0), diagnose=False)
    message = str(info.value)
    assert "friction between the knots" in info.value.binding, message
    assert len(message.splitlines()) <= 2


def test_replans_pass_their_dense_check(gait_robot, gait_plan):
    """A flight re-plan from a launch off the plan and a phase A re-plan from a touchdown off
    it, each checked at 64 points per interval within the bounds it was planned in."""
    q, v = gait_plan.liftoff_state()
    v = v + np.array([0.0, 0.0, 0.05, -0.1])
    x = np.concatenate([q[2:], v[2:]])
    com, com_velocity = gait_robot.com(q), gait_robot.com_velocity(q, v)
    flight = FlightReplanner(gait_robot, gait_plan)
    replanned = flight.replan(x, com, com_velocity, gait_plan.durations["A"] + 0.05)
    assert replanned is not None and replanned.margins is not None
    launch = Launch(com, com_velocity)
    dense = check_plan(replanned, 64, flight.limits, ("F", "A"), launch)
    assert dense.violations() == [], dense
    x_a = gait_plan.knots["A"][:, 0] + np.array([0.01, -0.01, 0.05, 0.0])
    phase_a = PhaseAReplanner(gait_robot, gait_plan, PlanSettings(clearance=0.005))
    replanned = phase_a.replan(x_a, gait_plan.durations["A"] + 0.1)
    assert replanned is not None
    dense = check_plan(replanned, 64, phase_a.limits, ("A",))
    assert dense.violations() == [], dense
    assert phase_a.limits.clearance == 0.005


def test_placement_moves_a_near_point_and_turns_on_free_ones():
    points = Placement({"B": 4})
    assert points.place("B", 2, 0.3, near=0.05)
    assert points.count() == {"B": 1}
    assert points.place("B", 2, 0.32, near=0.05)  # moved, not a second one
    assert points.count() == {"B": 1} and points.places["B"][0, 2] == 0.32
    assert not points.place("B", 2, 0.32, near=0.05)  # already there
    assert points.place("B", 2, 0.8, near=0.05) and points.place("B", 2, 0.6, near=0.05)
    assert points.count() == {"B": 3}
    assert points.place("B", 2, 0.9, near=0.05)  # all on: the nearest (0.8) moves
    assert sorted(points.places["B"][:, 2]) == [0.32, 0.6, 0.9]
    parameters = points.parameters()
    assert parameters["ON_B"].sum() == 3 and parameters["R_B"].shape == (3, 4)
