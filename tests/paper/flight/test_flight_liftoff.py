"""Flight from the lift-off planner's x_lo and from the lift-off controller's actual lift-off.

The lift-off of section 3 needs up to ~57 N m on U_d (tests/paper/liftoff/test_liftoff.py), so
these tests use an 80 N m elbow, as the lift-off tests do, and the flight planner L_d was
computed for (:func:`default_flight_planner`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from shared import perturbed_liftoffs

from pinhop.paper.flight.controller import FlightController, PDHoldController
from pinhop.paper.flight.planner import FlightPlanner
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import plan_liftoff
from pinhop.paper.liftoff.zero_dynamics import default_flight_planner
from pinhop.robot.model import AcrobotParams, load_acrobot
from pinhop.sim.simulate import simulate

PHI_D = math.radians(60.0)
THETA_TD = (math.radians(120.0), math.radians(30.0))  # the paper's (120, -30) deg
DS = np.linspace(-0.4, 0.2, 13)


class _StanceThenFlight:
    """Lift-off controller in stance, flight controller in flight."""

    def __init__(self, stance, flight):
        self.stance, self.flight = stance, flight

    def torque(self, t, q, v, phase):
        return (self.stance if phase == "stance" else self.flight).torque(t, q, v, phase)

    def on_event(self, event):
        self.stance.on_event(event)
        self.flight.on_event(event)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot(params=AcrobotParams(torque_limit=80.0))


@pytest.fixture(scope="module")
def planner(robot):
    return default_flight_planner(robot, THETA_TD)


@pytest.fixture(scope="module")
def liftoff_plan(robot, planner):
    return plan_liftoff(robot, PHI_D, THETA_TD, ds=DS, planner=planner)


def _flight_checks(robot, traj, t_lo, plan):
    """Touchdown errors and the physics residuals of the flight after the lift-off at t_lo."""
    flight = np.flatnonzero((traj.phase == "flight") & (traj.t >= t_lo))
    q_lo, v_lo = traj.q[flight[0]], traj.v[flight[0]]
    momentum = np.array([robot.angular_momentum(traj.q[k], traj.v[k]) for k in flight])
    com = np.array([robot.com(traj.q[k]) for k in flight])
    dt = traj.t[flight] - t_lo
    c0, w0 = robot.com(q_lo), robot.com_velocity(q_lo, v_lo)
    g = robot.model.gravity.linear[2]  # [m/s^2], negative: z is up
    parabola = np.stack([c0[0] + w0[0] * dt, c0[1] + w0[1] * dt + 0.5 * g * dt**2], -1)
    touchdown = next(e for e in traj.events if e.kind == "touchdown" and e.t > t_lo)
    return {
        "error_deg": np.degrees(touchdown.q[2:] - np.array(THETA_TD)),
        "timing": touchdown.t - plan.t_f,
        "rate2": float(touchdown.v[3]),
        "momentum_rel": float(np.abs(momentum / momentum[0] - 1.0).max()),
        "com_error": float(np.abs(com - parabola).max()),
        "peak_torque": float(np.abs(traj.tau[flight]).max()),
        "saturated": bool(traj.tau_saturated[flight].any()),
        "foot_max": float(traj.q[flight, 1].max()),
        "first_events": [e.kind for e in traj.events if e.t <= touchdown.t],
    }


def test_flight_from_the_planned_liftoff_state(robot, planner, liftoff_plan):
    x_lo = liftoff_plan.liftoff
    controller = FlightController(robot, THETA_TD, planner, strict=False)
    traj = simulate(
        robot,
        controller,
        x_lo.q,
        x_lo.v,
        liftoff_plan.t_f + 0.01,
        "flight",
        mu=math.inf,
        max_step=0.005,
    )
    plan = controller.plans[0]
    s = _flight_checks(robot, traj, 0.0, plan)
    baseline = simulate(
        robot,
        PDHoldController(THETA_TD[1]),
        x_lo.q,
        x_lo.v,
        liftoff_plan.t_f + 0.1,
        phase="flight",
        mu=math.inf,
        max_step=0.005,
    )
    base_td = baseline.events_of("touchdown")
    base_error = np.degrees(base_td[0].q[2:] - np.array(THETA_TD)) if base_td else None
    print(
        f"\nplanned x_lo: L = {plan.momentum:.4f}, t_f = {plan.t_f:.4f} s (lift-off plan "
        f"{liftoff_plan.t_f:.4f} s), interval {np.degrees(plan.interval).round(3)} deg; "
        f"error {s['error_deg']} deg, timing {1e3 * s['timing']:+.4f} ms, |theta2dot| "
        f"{abs(s['rate2']):.2e} rad/s, peak |tau| {s['peak_torque']:.2f} N m; PD hold: "
        f"{[e.kind for e in baseline.events]}, error {base_error} deg"
    )
    assert plan.t_f == pytest.approx(liftoff_plan.t_f, abs=1e-9)
    assert s["first_events"] == ["touchdown"]
    assert np.abs(s["error_deg"]).max() < 0.2
    assert abs(s["timing"]) < 2e-3
    assert s["momentum_rel"] < 1e-8
    assert s["com_error"] < 1e-8
    assert not s["saturated"]
    assert s["foot_max"] >= 0.005


def test_flight_after_the_liftoff_controller(robot, planner, liftoff_plan):
    stance = LiftoffController(robot, liftoff_plan, replan=False, planner=planner)
    flight = FlightController(robot, THETA_TD, planner, strict=False)
    q0, v0 = liftoff_plan.arc.start
    t_end = liftoff_plan.arc.duration + liftoff_plan.t_f + 0.05
    traj = simulate(
        robot,
        _StanceThenFlight(stance, flight),
        q0,
        v0,
        t_end,
        mu=math.inf,
        stop_after=("touchdown",),
    )
    liftoff = traj.events_of("liftoff")[0]
    plan = flight.plans[0]
    s = _flight_checks(robot, traj, liftoff.t, plan)
    print(
        f"\nactual lift-off at {liftoff.t:.4f} s: L = {plan.momentum:.4f} (L_d "
        f"{liftoff_plan.desired_momentum:.4f}), flight {plan.t_f - liftoff.t:.4f} s, interval "
        f"{np.degrees(plan.interval).round(3)} deg; error {s['error_deg']} deg, timing "
        f"{1e3 * s['timing']:+.4f} ms, |theta2dot| {abs(s['rate2']):.2e} rad/s, peak |tau| "
        f"{s['peak_torque']:.2f} N m, foot acceleration at lift-off "
        f"{liftoff.info['foot_acceleration'][1]:.2f} m/s^2"
    )
    assert s["first_events"] == ["liftoff", "touchdown"]
    assert liftoff.info["foot_acceleration"][1] >= 1.0
    assert np.abs(s["error_deg"]).max() < 0.2
    assert abs(s["timing"]) < 2e-3
    assert s["momentum_rel"] < 1e-8
    assert s["com_error"] < 1e-8
    assert not s["saturated"]
    assert s["foot_max"] >= 0.005


def test_perturbed_around_the_planned_liftoff_state(robot):
    """20 seeded perturbations of x_lo planned with the flight planner's default nominal path."""
    planner = FlightPlanner(robot, THETA_TD)
    x_lo = plan_liftoff(robot, PHI_D, THETA_TD, ds=DS, planner=planner).liftoff
    errors, verdicts = [], []
    for q, v in perturbed_liftoffs(robot, (x_lo.q, x_lo.v)):
        verdict = planner.plan(0.0, q, v, strict=False)
        controller = FlightController(robot, THETA_TD, planner, strict=False)
        traj = simulate(
            robot, controller, q, v, verdict.t_f + 0.02, "flight", mu=math.inf, max_step=0.005
        )
        touchdown = traj.events[0]
        assert touchdown.kind == "touchdown"
        errors.append(float(np.abs(np.degrees(touchdown.q[2:] - np.array(THETA_TD))).max()))
        verdicts.append(verdict.reachable)
    errors = np.array(errors)
    print(
        f"\naround x_lo = {np.degrees(x_lo.q[2:]).round(2)} deg: within 1 deg "
        f"{(errors < 1.0).sum()}/20, reachable {sum(verdicts)}/20, errors [deg] {errors.round(4)}"
    )
    assert (errors < 1.0).sum() >= 18
    assert all(e < 1.0 for e, ok in zip(errors, verdicts, strict=True) if ok)
