"""The flight re-planned with phase A from a launch off the plan (pinhop.plan.replan), held to
Pinocchio: the foot reaches the ground at the re-planned touchdown on the CoM's parabola, phase
A starts from Pinocchio's impact map of the landing state and ends at rest at theta_eq, and a
re-plan in flight continues the torque."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.contact.laws import touchdown_impact
from pinhop.plan.replan import FlightReplanner


def _launch(robot, plan, rates):
    """The plan's release state with its joint rates changed by ``rates`` (the foot at rest):
    (x, CoM relative to the foot, CoM velocity)."""
    q, v = plan.liftoff_state()
    v = v + np.array([0.0, 0.0, *rates])
    x = np.concatenate([q[2:], v[2:]])
    return x, robot.com(q) - robot.foot_position(q), robot.com_velocity(q, v)


@pytest.fixture(scope="module")
def replanned(gait_robot, gait_plan):
    x, com, com_velocity = _launch(gait_robot, gait_plan, (0.05, -0.1))
    plan = FlightReplanner(gait_robot, gait_plan).replan(
        x, com, com_velocity, gait_plan.durations["A"] + 0.05
    )
    assert plan is not None
    return x, com, com_velocity, plan


def test_replan_starts_at_the_launch_and_lands_on_the_ground(gait_robot, replanned):
    x, com, com_velocity, plan = replanned
    np.testing.assert_allclose(plan.knots["F"][:, 0], x, atol=1e-9)
    t_f = plan.durations["F"]
    x_td = plan.knots["F"][:, -1]
    q_td = np.array([0.0, 0.0, x_td[0], x_td[1]])
    com_td = com + com_velocity * t_f + np.array([0.0, -0.5 * gait_robot.g * t_f**2])
    foot = com_td - (gait_robot.com(q_td) - gait_robot.foot_position(q_td))
    assert foot[1] == pytest.approx(0.0, abs=1e-7)


def test_phase_a_starts_from_pinocchios_impact_and_ends_at_rest(gait_robot, gait_plan, replanned):
    _, _, com_velocity, plan = replanned
    t_f = plan.durations["F"]
    x_td = plan.knots["F"][:, -1]
    q = np.array([0.0, 0.0, x_td[0], x_td[1]])
    v_com = com_velocity + np.array([0.0, -gait_robot.g * t_f])
    v_base = v_com - gait_robot.com_jacobian(q)[:, 2:] @ x_td[2:]
    impact = touchdown_impact(gait_robot, q, np.concatenate([v_base, x_td[2:]]), mu=1.0)
    a = plan.knots["A"]
    np.testing.assert_allclose(a[:2, 0], x_td[:2], atol=1e-9)
    np.testing.assert_allclose(a[2:, 0], impact.v_plus[2:], atol=1e-6)
    # the impulse inside the planning cone (0.8 mu)
    assert impact.check.normal_margin > 0.0
    assert impact.check.friction_ratio <= gait_plan.settings.friction_margin + 1e-6
    np.testing.assert_allclose(a[:, -1], [*gait_plan.theta_eq, 0.0, 0.0], atol=1e-9)
    assert plan.durations["A"] <= gait_plan.durations["A"] + 0.05 + 1e-6  # IPOPT tolerance


def test_replan_lands_near_the_planned_posture(gait_plan, replanned):
    """Within the re-plan's trust region (2 deg) of the plan's touchdown posture."""
    _, _, _, plan = replanned
    off = plan.knots["F"][:2, -1] - gait_plan.knots["F"][:2, -1]
    assert np.all(np.abs(off) <= math.radians(2.0) + 1e-9), np.degrees(off)


def test_replan_in_flight_continues_the_torque(gait_robot, gait_plan):
    current, elapsed = gait_plan, 0.15
    q, v = current.flight_state(elapsed)
    q_lo, _ = gait_plan.liftoff_state()
    com = gait_robot.com(q) - gait_robot.foot_position(q_lo)
    torque = float(current.torque("F", elapsed)) + 0.5
    x = current.state("F", elapsed)
    plan = FlightReplanner(gait_robot, gait_plan).replan(
        x,
        com,
        gait_robot.com_velocity(q, v),
        gait_plan.durations["A"] + 0.05,
        current,
        elapsed,
        elapsed,
        torque,
    )
    assert plan is not None
    assert plan.torques["F"][0] == pytest.approx(torque, abs=1e-9)
    np.testing.assert_allclose(plan.knots["F"][:, 0], x, atol=1e-9)
