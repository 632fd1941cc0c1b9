"""Phase B by forward shooting (issue 5): the plan, its closed loop from x_eq, bad settings.

The plan is the gait's nominal one (tests/conftest.py). The closed loop runs in the real
Pinocchio simulation on the gait's world, the paper's ideal contact (``GAIT_WORLD``, mu = inf:
the lift-off stance needs it): phase B is held to mu = 1 and lam_z >= lam_min on states sampled
every millisecond from the dense output, then the lift-off stance and the flight controller to
the touchdown.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.contact import stance_dynamics
from pinhop.control.flight import FlightController
from pinhop.control.phase_b_forward import ForwardPhaseBController, plan_phase_b_forward
from pinhop.errors import PlanningError
from pinhop.gait import GAIT_WORLD
from pinhop.simulate import simulate

SAMPLE = 1e-3
LIFTOFF_DIRECTION_TOL = 0.1  # [deg] the lift-off issue's nominal acceptance
LIFTOFF_MOMENTUM_TOL = 0.005  # [-] relative
TOUCHDOWN_TOL = 0.05  # [deg]
PERTURBED_DIRECTION_TOL, PERTURBED_MOMENTUM_TOL, PERTURBED_TOUCHDOWN_TOL = 0.5, 0.02, 1.0


def _hop(robot, plan, targets, q0, v0):
    """Phase B + lift-off stance + flight from (q0, v0) at t = 0, to the touchdown."""
    planner = targets.flight_planner(robot)
    flight = FlightController(robot, targets.theta_td, planner)
    controller = ForwardPhaseBController(
        robot, plan, 0.0, then=flight, phi_d=targets.phi_d, planner=planner
    )

    traj = simulate(
        robot, controller, q0, v0, 2.0, "stance", world=GAIT_WORLD, stop_after=("touchdown",)
    )
    return traj, controller, planner


def _liftoff_errors(robot, traj, targets, planner):
    from pinhop.control.flight_plan import exact_momentum

    liftoff = traj.events_of("liftoff")[0]
    velocity = robot.com_velocity(liftoff.q, liftoff.v)
    direction = math.degrees(math.atan2(velocity[1], velocity[0]) - targets.phi_d)
    desired = exact_momentum(robot, liftoff.q, liftoff.v, targets.theta_td, planner)
    momentum = (robot.angular_momentum(liftoff.q, liftoff.v) - desired) / desired
    touchdown = traj.events_of("touchdown")[0]
    posture = np.degrees(touchdown.q[2:] - np.asarray(targets.theta_td))
    return direction, momentum, posture, liftoff, touchdown


def test_plan_meets_the_liftoff_conditions_inside_every_bound(gait_robot, gait_plan):
    plan, targets = gait_plan.phase_b, gait_plan.targets
    assert abs(plan.direction_error) < 1e-8 and abs(plan.momentum_error) < 1e-8
    assert plan.t_pl >= 0.1 - 1e-9 and plan.t_lo == pytest.approx(plan.t_pl + 0.1)
    assert plan.lambda_margin > 0.0 and plan.lambda_min == pytest.approx(0.05 * gait_robot.weight)
    assert plan.friction_ratio < 0.9 * targets.mu
    assert plan.peak_torque <= 0.9 * gait_robot.torque_limit
    # the stance starts at rest at x_eq (CoM above the foot) with the balance torque
    assert np.allclose(plan.states[0, 2:], 0.0) and abs(gait_robot.com(plan.q_eq)[0]) < 1e-12
    assert plan.torque(0.0) == pytest.approx(float(plan.coefficients[0]))
    # x_pl: on the ground, CoM velocity not yet at lift-off (lam_z > lam_min there)
    q_pl, v_pl = plan.x_pl()
    assert np.allclose([*q_pl[2:], *v_pl[2:]], plan.state(plan.t_pl)) and q_pl[1] == 0.0
    k = int(np.searchsorted(plan.times, plan.t_pl))
    assert plan.forces[k, 1] > plan.lambda_min


def test_closed_loop_from_x_eq_lifts_off_and_lands(gait_robot, gait_plan):
    robot, plan, targets = gait_robot, gait_plan.phase_b, gait_plan.targets
    traj, controller, planner = _hop(robot, plan, targets, plan.q_eq, np.zeros(4))
    assert [e.kind for e in traj.events] == ["liftoff", "touchdown"]
    direction, momentum, posture, liftoff, touchdown = _liftoff_errors(
        robot, traj, targets, planner
    )
    assert abs(direction) < LIFTOFF_DIRECTION_TOL and abs(momentum) < LIFTOFF_MOMENTUM_TOL
    assert np.abs(posture).max() < TOUCHDOWN_TOL
    assert liftoff.t == pytest.approx(plan.t_lo, abs=1e-3)  # by lam_z = 0, where planned
    # phase B (mu = 1) on 1 ms samples of the dense output, with the controller's torque
    times = np.arange(0.0, controller.t_pl, SAMPLE)
    qs, vs = traj.sample(times)
    for t, q, v in zip(times, qs, vs, strict=True):
        lam = stance_dynamics(robot, q, v, controller.torque(t, q, v, "stance")).lam
        assert lam[1] >= plan.lambda_min - 1e-9
        assert abs(lam[0]) <= targets.mu * lam[1] + 1e-9
    # the touchdown impulse is compressive (the paper's no-slip impact; its cone ratio is
    # reported by the gait's metrics, see pinhop/gait.py)
    assert touchdown.info["impulse"][1] > 0.0


def test_closed_loop_replans_from_a_perturbed_start(gait_robot, gait_plan):
    robot, plan, targets = gait_robot, gait_plan.phase_b, gait_plan.targets
    q0 = plan.q_eq + np.radians([0.0, 0.0, 0.2, -0.3])
    v0 = np.array([0.0, 0.0, 0.01, -0.02])
    traj, controller, planner = _hop(robot, plan, targets, q0, v0)
    assert controller.replanned and controller.replan_error is None
    direction, momentum, posture, _, _ = _liftoff_errors(robot, traj, targets, planner)
    assert abs(direction) < PERTURBED_DIRECTION_TOL
    assert abs(momentum) < PERTURBED_MOMENTUM_TOL
    assert np.abs(posture).max() < PERTURBED_TOUCHDOWN_TOL


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"terms": 2}, "terms=2"),
        ({"lambda_min": math.nan}, "lambda_min=nan"),
        ({"tail": 0.0}, "tail=0.0"),
    ],
)
def test_bad_settings_are_named(gait_robot, gait_plan, kwargs, match):
    targets = gait_plan.targets
    settings = {"lambda_min": 1.0, **kwargs}
    with pytest.raises(PlanningError, match=match):
        plan_phase_b_forward(
            gait_robot,
            targets.theta2_eq,
            targets.phi_d,
            targets.flight_planner(gait_robot),
            **settings,
        )
