"""Flight that lands with a chosen elbow rate, then phase A from the real touchdown (issues 4/5).

With phi_d = 55 deg and theta_td = (105, -10) deg (ours) the impact of a landing with
theta2dot = 0 leaves no phase A; landed with the elbow moving it does (benchmarks/gait_targets.py),
here for theta2dot = -2 (the brief's), -1 and -4 rad/s.
The flight planner's ``theta2_rate_td`` plans that landing; the lift-off is planned with the same
planner so that L_d is exact for it. Everything runs in the real Pinocchio simulation: lift-off
controller from the start of U_dC, flight controller to the touchdown (default 80 N m elbow),
then phase A at mu = 1, sampled from the dense output every millisecond.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from pinhop.contact.laws import stance_dynamics
from pinhop.control.qp.terms import stance_affine
from pinhop.errors import PlanningError
from pinhop.paper.flight.controller import FlightController, PDHoldController
from pinhop.paper.flight.maps import NoTouchdownError, Theta2Path, flight_rotation
from pinhop.paper.flight.planner import FlightPlanner, exact_momentum
from pinhop.paper.hop import HopController
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import plan_liftoff
from pinhop.paper.liftoff.zero_dynamics import NOMINAL_FOLD
from pinhop.paper.phase_a.controller import PhaseAController
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate

PHI_D = math.radians(55.0)
THETA_TD = (math.radians(105.0), math.radians(-10.0))
RATE_TD = -2.0  # [rad/s] elbow rate at touchdown (the brief's)
LANDING_RATES = (RATE_TD, -1.0, -4.0)  # [rad/s] the band where the exploration found phase A
DS = np.arange(-0.45, 0.101, 0.025)  # lift-off offsets d [m], as benchmarks/gait_targets.py
MU, T_A, T_HOLD, SAMPLE = 1.0, 4.0, 1.0, 1e-3
POSTURE_TOL, TIMING_TOL, RATE_TOL = math.radians(0.2), 2e-3, 0.1
COM_TOL, REST_TOL, EQ_TOL = 1e-3, 1e-2, math.radians(0.5)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module", params=LANDING_RATES, ids=lambda w: f"rate{w:+g}")
def rate(request):
    return request.param


@pytest.fixture(scope="module")
def planner(robot, rate):
    return FlightPlanner(robot, THETA_TD, nominal_fold=NOMINAL_FOLD, theta2_rate_td=rate)


@pytest.fixture(scope="module")
def liftoff_plan(robot, planner):
    return plan_liftoff(robot, PHI_D, THETA_TD, ds=DS, planner=planner)


@pytest.fixture(scope="module")
def hop(robot, planner, liftoff_plan):
    flight = FlightController(robot, THETA_TD, planner)
    controller = HopController(LiftoffController(robot, liftoff_plan, planner=planner), flight)
    q0, v0 = liftoff_plan.arc.start
    traj = simulate(robot, controller, q0, v0, 3.0, mu=math.inf, stop_after=("touchdown",))
    return traj, flight


@pytest.fixture(scope="module")
def phase_a(robot, hop):
    touchdown = hop[0].events[-1]
    q = touchdown.q.copy()
    q[1] = 0.0
    v_plus = touchdown.info["v_plus"]
    controller = PhaseAController(robot, mu=MU)
    controller.start(touchdown.t, q, v_plus)
    t_end = touchdown.t + T_A + T_HOLD
    traj = simulate(robot, controller, q, v_plus, t_end, "stance", mu=MU, t0=touchdown.t)
    return touchdown, controller, traj


def _path(rate_td=RATE_TD):
    start = (math.radians(-40.0), 3.0, -20.0)
    return Theta2Path.plan(0.1, 0.4, start, THETA_TD[1], 0.7, rate_td, 0.5)


# ---------------------------------------------------------------- the path and its rotation
def test_tail_ends_at_the_landing_rate_and_joins_the_manoeuvre():
    path = _path()
    eps = 1e-9
    before, after = np.array(path(path.t_s - eps)), np.array(path(path.t_s + eps))
    assert np.allclose(before, (THETA_TD[1], 0.0, 0.0), atol=1e-4)  # jerk x 1 ns in theta2ddot
    assert np.allclose(after, (THETA_TD[1], 0.0, 0.0), atol=1e-4)
    value, rate, _ = path(path.t_f)
    assert value == pytest.approx(THETA_TD[1], abs=1e-12)
    assert rate == pytest.approx(RATE_TD, abs=1e-12)
    # a late touchdown: the rate is kept
    assert path(path.t_f + 0.02) == pytest.approx((THETA_TD[1] + 0.02 * RATE_TD, RATE_TD, 0.0))
    # the rate is the derivative of the value, the acceleration that of the rate
    t = np.linspace(path.t0, path.t_f + 0.05, 2001)
    theta2, rate2, accel2 = path.evaluate(t)
    # away from the jerk step at t_s and the step of theta2ddot (6 w / T to 0) at t_f
    smooth = (np.abs(t - path.t_s) > 1e-3) & (np.abs(t - path.t_f) > 1e-3)
    assert np.allclose(np.gradient(theta2, t, edge_order=2)[smooth], rate2[smooth], atol=1e-3)
    assert np.allclose(np.gradient(rate2, t, edge_order=2)[smooth], accel2[smooth], atol=0.05)
    assert np.allclose([path(s) for s in t], np.stack([theta2, rate2, accel2], -1), atol=1e-12)


def test_rotation_with_the_tail_matches_quadrature_of_pinocchio_k(robot):
    """A = int dt / K1 and B = -int K2/K1 theta2dot dt, K from Pinocchio's centroidal map."""
    path = _path()

    def k(t):
        theta2, rate2, _ = path(t)
        k1, k2 = robot.K(np.array([0.0, 0.0, 0.0, theta2]))
        return k1, k2, rate2

    for t_f in (path.t_f, path.t_f + 0.03):  # on time, and a later landing (constant rate)
        a, b = flight_rotation(robot, path, t_f, t_start=0.2)
        points = [path.t_s, path.t_f]
        ref_a = quad(lambda t: 1.0 / k(t)[0], 0.2, t_f, points=points, epsabs=1e-13)[0]
        ref_b = -quad(lambda t: k(t)[1] / k(t)[0] * k(t)[2], 0.2, t_f, points=points)[0]
        assert a == pytest.approx(ref_a, rel=1e-10)
        assert b == pytest.approx(ref_b, abs=1e-10)
    # B depends on the end points only: the tail adds nothing to it up to t_f
    _, b_tail = flight_rotation(robot, path, path.t_f, t_start=path.t_s)
    assert abs(b_tail) < 1e-12


def test_landing_rate_keeps_t_f_and_the_manoeuvre(robot, rate, planner, liftoff_plan):
    q, v = liftoff_plan.liftoff.q, liftoff_plan.liftoff.v
    still = FlightPlanner(robot, THETA_TD, nominal_fold=NOMINAL_FOLD)
    assert planner.landing_time(q, v) == still.landing_time(q, v)
    t_f = planner.landing_time(q, v)
    moving, held = planner.nominal_path(0.0, q, v, t_f), still.nominal_path(0.0, q, v, t_f)
    assert moving.coefficients == held.coefficients
    assert held(t_f) == (THETA_TD[1], 0.0, 0.0)
    assert moving(t_f)[1] == pytest.approx(rate, abs=1e-12)
    # L_d is exact for the rate landed with: theta1(t_f) = theta1_td along the rate's path
    momentum = exact_momentum(robot, q, v, THETA_TD, planner)
    a, b = flight_rotation(robot, moving, t_f, planner.maps)
    assert float(q[2]) + a * momentum + b == pytest.approx(THETA_TD[0], abs=1e-12)
    assert liftoff_plan.desired_momentum == pytest.approx(momentum, abs=1e-9)
    a0, b0 = flight_rotation(robot, held, t_f, still.maps)
    miss = float(q[2]) + a * exact_momentum(robot, q, v, THETA_TD, still) + b - THETA_TD[0]
    print(
        f"\nL_d {momentum:.6f} kg m^2/s; with the hold's L_d the landing would miss theta1_td by "
        f"{math.degrees(miss):+.4f} deg (A {a:.6f} vs {a0:.6f} s/(kg m^2), "
        f"B {b:.6f} vs {b0:.6f} rad)"
    )


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"theta2_rate_td": math.nan}, "theta2_rate_td"),
        ({"theta2_rate_td": -2.0, "hold_fraction": 0.0}, "hold_fraction"),
    ],
)
def test_bad_landing_rate_raises(robot, kwargs, match):
    with pytest.raises(PlanningError, match=match):
        FlightPlanner(robot, THETA_TD, **kwargs)


def test_path_with_a_rate_needs_its_t_f():
    with pytest.raises(PlanningError, match="t_f"):
        Theta2Path.plan(0.0, 0.3, (0.0, 0.0, 0.0), 0.1, 0.0, -2.0)


@pytest.mark.parametrize("strict", [True, False])
def test_no_touchdown_ahead_holds_theta2_unless_strict(robot, strict):
    """A flight that starts on the ground, descending in theta_td: its landing is now."""
    q = np.array([0.0, 0.0, *THETA_TD])
    v = np.array([0.0, -1.0, 0.0, 0.5])
    planner = FlightPlanner(robot, THETA_TD, theta2_rate_td=RATE_TD)
    controller = FlightController(robot, THETA_TD, planner, strict=strict)
    if strict:
        with pytest.raises(NoTouchdownError):
            controller.torque(0.0, q, v, "flight")
        return
    hold = PDHoldController(THETA_TD[1]).torque(0.0, q, v, "flight")
    assert controller.torque(0.0, q, v, "flight") == hold
    assert controller.torque(0.001, q, v, "flight") == hold
    assert len(controller.replan_errors) == 1 and controller.plan is None


# ---------------------------------------------------------------- the real hop and phase A
def test_hop_lands_in_theta_td_with_the_planned_rate(robot, rate, liftoff_plan, hop):
    traj, flight = hop
    assert [e.kind for e in traj.events] == ["liftoff", "touchdown"]
    liftoff, touchdown = traj.events
    error = touchdown.q[2:] - np.array(THETA_TD)
    timing = (touchdown.t - liftoff.t) - liftoff_plan.t_f
    in_flight = traj.phase == "flight"
    momentum_error = robot.angular_momentum(liftoff.q, liftoff.v) - liftoff_plan.desired_momentum
    print(
        f"\nlift-off L - L_d {momentum_error:+.1e} kg m^2/s; touchdown posture error "
        f"{np.degrees(error)} deg, timing {timing:+.2e} s, "
        f"theta2dot- {touchdown.v[3]:+.6f} rad/s (asked {rate}), theta1dot- "
        f"{touchdown.v[2]:+.4f} rad/s, {len(flight.plans)} flight plan(s), peak flight torque "
        f"{np.abs(traj.tau[in_flight]).max():.2f} N m"
    )
    assert np.abs(error).max() < POSTURE_TOL
    assert abs(timing) < TIMING_TOL
    assert abs(touchdown.v[3] - rate) < RATE_TOL
    assert np.abs(traj.tau).max() <= robot.torque_limit
    impulse = touchdown.info["impulse"]
    assert impulse[1] > 0.0 and abs(impulse[0]) <= MU * impulse[1]


def test_phase_a_reaches_and_holds_the_equilibrium_from_the_real_touchdown(robot, phase_a):
    touchdown, controller, traj = phase_a
    q_td, v_plus = traj.q[0], traj.v[0]
    impulse = touchdown.info["impulse"]
    interval = controller.qp.torque_interval(stance_affine(robot, q_td, v_plus))
    times = np.arange(touchdown.t, traj.t_end, SAMPLE)
    qs, vs = traj.sample(times)
    theta_eq = controller.theta_eq
    offset = np.abs([robot.com(q)[0] - q[0] for q in qs])
    rest = np.abs(vs[:, 2:]).max(axis=1)
    posture = np.abs(qs[:, 2:] - theta_eq).max(axis=1)
    lam = np.array(
        [
            stance_dynamics(robot, q, v, controller.solve(t, q, v).tau).lam
            for t, q, v in zip(times, qs, vs, strict=True)
        ]
    )
    lam = np.vstack([lam, traj.lam])
    inside = (offset < COM_TOL) & (rest < REST_TOL) & (posture < EQ_TOL)
    outside = np.flatnonzero(~inside)
    settle = times[outside[-1] + 1] - touchdown.t if outside.size else 0.0
    print(
        f"\nimpulse {impulse} N s (ratio {abs(impulse[0]) / impulse[1]:.3f}), L_O "
        f"{robot.angular_momentum_about_foot(q_td, v_plus):+.3f} kg m^2/s, thetadot+ "
        f"{v_plus[2:]} rad/s, QP torque interval [{interval.low:.2f}, {interval.high:.2f}] N m; "
        f"theta_eq {np.degrees(theta_eq)} deg, settled (inside for good) {settle:.3f} s after the "
        f"touchdown; at T_a + 1 s: |x_G - x_O| {offset[-1]:.1e} m, |thetadot| {rest[-1]:.1e} "
        f"rad/s, posture {math.degrees(posture[-1]):.1e} deg; lam_z - lam_min >= "
        f"{lam[:, 1].min() - controller.lambda_min:.3f} N, |lam_x|/lam_z <= "
        f"{np.max(np.abs(lam[:, 0]) / lam[:, 1]):.3f}"
    )
    assert traj.events == []
    assert traj.t_end == pytest.approx(touchdown.t + T_A + T_HOLD)
    assert times[-1] - touchdown.t > T_A + T_HOLD - 2 * SAMPLE
    assert outside.size < times.size and settle <= T_A  # reached within T_a, held to T_a + 1 s
    assert lam[:, 1].min() >= controller.lambda_min
    assert np.all(np.abs(lam[:, 0]) <= MU * lam[:, 1])
