"""The gait's flight lands in the planned posture when the touchdown comes earlier or later
than planned (section 4's purpose: theta_td at the actual t_f): the flight's path is re-timed
to the touchdown predicted from the CoM's parabola."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control.landing import LandingClock
from pinhop.gait import GaitController
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Event
from pinhop.world import World


def test_landing_clock_predicts_the_planned_flight(gait_robot, gait_plan):
    """From the plan's lift-off state the predicted flight is the plan's (the same parabola
    and touchdown posture, computed independently by Pinocchio)."""
    q, v = gait_plan.liftoff_state()
    clock = LandingClock(gait_robot, gait_plan, q[1])
    assert clock.remaining(q, v) == pytest.approx(gait_plan.durations["F"], abs=1e-9)
    q_td, v_td = gait_plan.touchdown_state()
    assert clock.remaining(q_td, v_td) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("dz", [-0.04, 0.04])
def test_late_or_early_touchdown_lands_in_the_planned_posture(gait_robot, gait_plan, dz):
    """A launch dz [m/s] faster or slower upward: the flight lasts about 10 ms longer or
    shorter than planned, and the posture at the actual touchdown is within 1 deg of the
    plan's (measured 0.76-0.80 deg in theta1; tracking the plan's clock instead lands
    2.6-2.9 deg off). The rest of the error is the angular momentum's share of the rotation,
    L / I11 times the change of the flight time, which no re-timing of the shape removes."""
    q, v = gait_plan.liftoff_state()
    v = v + np.array([0.0, dz, 0.0, 0.0])
    controller = GaitController(gait_robot, gait_plan)
    controller.release(0.0)
    controller.on_event(Event("liftoff", 0.0, q, v))
    flight = simulate(
        gait_robot,
        controller,
        q,
        v,
        2 * gait_plan.durations["F"],
        "flight",
        world=World(mu=1.0),
        rate=1000.0,
        stop_after=("touchdown",),
    )
    touchdown = flight.events_of("touchdown")[0]
    assert abs(touchdown.t - gait_plan.durations["F"]) >= 0.005
    q_plan, _ = gait_plan.touchdown_state()
    error = np.degrees(touchdown.q[2:] - q_plan[2:])
    assert np.all(np.abs(error) <= 1.0), error
