"""Touchdown impact and phase A (section 5.2.2) in the real Pinocchio simulation (issue 5).

The nominal touchdown is the paper's posture theta_td = (120, -30) deg, ours (120, 30) deg, with
the CoM moving forward and down at 2.5 m/s, 40 deg below the horizontal, and L = -3 kg m^2/s:
a landing that carries the momentum about the foot forward (L_O = -4.07 kg m^2/s), so that the
robot can vault over the foot. Checks sample the dense output every millisecond.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop import load_acrobot
from pinhop.contact.laws import stance_dynamics, touchdown_impact
from pinhop.control.qp.solver import StanceQP
from pinhop.control.qp.terms import stance_affine
from pinhop.errors import ControllerError, InfeasibleError, PlanningError
from pinhop.paper.flight.controller import FlightController
from pinhop.paper.flight.planner import FlightPlanner, ballistic_liftoff_state
from pinhop.paper.phase_a.controller import (
    BalanceController,
    PhaseAController,
    Theta2Curve,
    balance_gain,
    collocated_rhs,
    equilibrium_theta1,
    plan_phase_a,
    pre_impact_state,
)
from pinhop.sim.simulate import simulate

MU = 1.0
T_A = 4.0
THETA_TD = (math.radians(120.0), math.radians(30.0))
SPEED, DESCENT, MOMENTUM = 2.5, math.radians(-40.0), -3.0
COM_TOL, RATE_TOL, POSTURE_TOL = 1e-3, 1e-2, math.radians(0.5)
SAMPLE = 1e-3
PAPER_THETA2_EQ = math.radians(112.0)  # the paper's theta_eq = (70.2, 248) deg is ours (70.2, 112)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def touchdown(robot):
    velocity = (SPEED * math.cos(DESCENT), SPEED * math.sin(DESCENT))
    q, v_minus = pre_impact_state(robot, THETA_TD, velocity, MOMENTUM)
    return q, v_minus, touchdown_impact(robot, q, v_minus, MU)


def _run_phase_a(robot, q, v, theta2_target=None):
    controller = PhaseAController(robot, mu=MU, theta2_target=theta2_target)
    controller.start(0.0, q, v)
    traj = simulate(robot, controller, q, v, T_A + 1.0, phase="stance", mu=MU)
    return controller, traj, _assess(robot, controller, traj)


def _assess(robot, controller, traj):
    """Settling time (1 ms samples) and the contact margins (1 ms samples, integrator steps)."""
    times = np.arange(0.0, traj.t_end, SAMPLE)
    qs, vs = traj.sample(times)
    theta_eq = controller.theta_eq
    offsets = np.array([robot.com(q)[0] - q[0] for q in qs])
    inside = (
        (np.abs(offsets) < COM_TOL)
        & (np.abs(vs[:, 2:]).max(axis=1) < RATE_TOL)
        & (np.abs(qs[:, 2:] - theta_eq).max(axis=1) < POSTURE_TOL)
    )
    outside = np.flatnonzero(~inside)
    if outside.size == 0:
        settle = 0.0
    elif outside[-1] == times.size - 1:
        settle = math.inf
    else:
        settle = float(times[outside[-1] + 1])  # inside from here to the end (T_a + 1 s)
    # contact force at the 1 ms samples of the dynamic part (to 1 s after the handover: the
    # robot is then at rest), and at every integrator step over the whole run
    dynamic = times <= (controller.t_handover or traj.t_end) + 1.0
    lam = np.array(
        [
            stance_dynamics(robot, q, v, controller.solve(t, q, v).tau).lam
            for t, q, v in zip(times[dynamic], qs[dynamic], vs[dynamic], strict=True)
        ]
    )
    lam = np.vstack([lam, traj.lam])
    return {
        "settle": settle,
        "events": [e.kind for e in traj.events],
        "t_end": traj.t_end,
        "normal_margin": float(lam[:, 1].min() - controller.lambda_min),
        "friction_ratio": float(np.max(np.abs(lam[:, 0]) / lam[:, 1])),
        "final": (offsets[-1], np.abs(vs[-1, 2:]).max(), np.abs(qs[-1, 2:] - theta_eq).max()),
    }


@pytest.fixture(scope="module")
def nominal(robot, touchdown):
    q, _, impact = touchdown
    return _run_phase_a(robot, q, impact.v_plus)


@pytest.fixture(scope="module")
def nominal_to_paper_theta_eq(robot, touchdown):
    q, _, impact = touchdown
    return _run_phase_a(robot, q, impact.v_plus, PAPER_THETA2_EQ)


# ---------------------------------------------------------------- impact
def test_nominal_impact_is_compressive_and_in_the_cone(robot, touchdown):
    q, v_minus, impact = touchdown
    print(
        f"\nimpulse {impact.impulse} N s, |Lx|/Lz = {impact.check.friction_ratio:.3f}, "
        f"v+ = {impact.v_plus}, L_O = {robot.angular_momentum_about_foot(q, v_minus):.3f}"
    )
    assert impact.impulse[1] > 0
    assert abs(impact.impulse[0]) <= MU * impact.impulse[1]
    # the impulse acts at the foot: the momentum about the foot is conserved
    before = robot.angular_momentum_about_foot(q, v_minus)
    assert robot.angular_momentum_about_foot(q, impact.v_plus) == pytest.approx(before, abs=1e-9)


def test_flight_nominal_touchdown_impulse_is_compressive_and_in_the_cone(robot):
    """The touchdown the flight controller produces from its nominal lift-off (flight issue)."""
    planner = FlightPlanner(robot, THETA_TD)
    bracket = (math.radians(-70.0), math.radians(-60.0))
    q0, v0 = ballistic_liftoff_state(
        robot, math.radians(90.0), 2.5, math.radians(60.0), bracket, planner
    )
    traj = simulate(
        robot,
        FlightController(robot, THETA_TD, planner),
        q0,
        v0,
        0.6,
        phase="flight",
        mu=math.inf,
        max_step=0.005,
    )
    event = traj.events_of("touchdown")[0]
    impact = touchdown_impact(robot, event.q, event.v, MU)
    interval = StanceQP(robot, mu=MU).torque_interval
    q = event.q.copy()
    q[1] = 0.0
    feasible = interval(stance_affine(robot, q, impact.v_plus))
    print(
        f"\nflight touchdown at t = {event.t:.4f} s: impulse {impact.impulse} N s, |Lx|/Lz = "
        f"{impact.check.friction_ratio:.3f}, L_O = "
        f"{robot.angular_momentum_about_foot(event.q, event.v):.3f} kg m^2/s, v+ = "
        f"{impact.v_plus}; stance torques keeping lam_z >= lam_min and the cone: "
        f"[{feasible.low:.3f}, {feasible.high:.3f}] N m"
    )
    assert impact.impulse[1] > 0
    assert abs(impact.impulse[0]) <= MU * impact.impulse[1]


# ---------------------------------------------------------------- building blocks
def test_theta2_curve_matches_the_impact_and_ends_at_rest():
    curve = Theta2Curve(start=0.5, rate=-0.7, end=1.2, duration=0.5, bump=0.3)
    assert curve(0.25)[0] == pytest.approx(Theta2Curve(0.5, -0.7, 1.2, 0.5)(0.25)[0] + 0.3)
    assert curve(0.0)[:2] == pytest.approx((0.5, -0.7), abs=1e-12)
    assert curve(0.5) == (1.2, 0.0, 0.0)
    assert curve(0.5 - 1e-9)[:2] == pytest.approx((1.2, 0.0), abs=1e-7)
    step = 1e-6
    for t in (0.05, 0.2, 0.41):
        _, rate, accel = curve(t)
        assert rate == pytest.approx(
            (curve(t + step)[0] - curve(t - step)[0]) / (2 * step), abs=1e-7
        )
        assert accel == pytest.approx(
            (curve(t + step)[1] - curve(t - step)[1]) / (2 * step), abs=1e-6
        )
    with pytest.raises(PlanningError, match="duration=0"):
        Theta2Curve(0.0, 0.0, 1.0, 0.0)


@pytest.mark.parametrize("theta2_deg", [-150.0, -60.0, 0.0, 69.0, 112.0, 170.0])
def test_equilibrium_puts_the_com_above_the_foot(robot, theta2_deg):
    theta2 = math.radians(theta2_deg)
    theta1 = equilibrium_theta1(robot, theta2)
    com = robot.com(np.array([0.0, 0.0, theta1, theta2]))
    assert abs(com[0]) < 1e-12
    assert com[1] > 0
    # an equilibrium: the gravity torque on theta1 vanishes
    assert abs(robot.gravity(np.array([0.0, 0.0, theta1, theta2]))[2]) < 1e-12


def test_collocated_model_matches_stance_dynamics(robot):
    x = np.array([1.3, 0.4, 0.7, -0.3])
    q, v = np.array([0.0, 0.0, *x[:2]]), np.array([0.0, 0.0, *x[2:]])
    tau = 3.0
    a = stance_dynamics(robot, q, v, tau).a
    assert collocated_rhs(robot, x, a[3]) == pytest.approx(
        np.concatenate([x[2:], a[2:]]), abs=1e-10
    )


def test_balance_gain_stabilises_the_linearisation(robot):
    theta_eq = np.array([equilibrium_theta1(robot, 1.2), 1.2])
    gain = balance_gain(robot, theta_eq)
    x_eq = np.array([*theta_eq, 0.0, 0.0])
    step = 1e-6
    closed = np.column_stack(
        [
            (
                collocated_rhs(robot, x_eq + step * e, -gain @ (step * e))
                - collocated_rhs(robot, x_eq - step * e, gain @ (step * e))
            )
            / (2 * step)
            for e in np.eye(4)
        ]
    )
    assert np.linalg.eigvals(closed).real.max() < -0.1


def test_plan_reaches_the_top_at_rest(robot, touchdown):
    q, _, impact = touchdown
    plan = plan_phase_a(robot, q, impact.v_plus, mu=MU)
    print(
        f"\nplan: theta_eq = {np.degrees(plan.theta_eq)} deg, energy gap {plan.energy_gap:.2e} J, "
        f"lam_z >= {plan.min_normal_force:.3f} N, |lam_x|/lam_z <= {plan.max_friction_ratio:.3f}, "
        f"|tau| <= {plan.max_torque:.3f} N m"
    )
    assert abs(plan.energy_gap) < 1e-9
    assert plan.max_friction_ratio < 0.9 * MU
    assert plan.min_clearance > 0


def test_backward_falling_touchdown_has_no_vault(robot):
    """Landing behind the foot while spinning backwards (L_O > 0): rejected before the QP runs."""
    velocity = (2.5 * math.cos(math.radians(-60.0)), 2.5 * math.sin(math.radians(-60.0)))
    q, v_minus = pre_impact_state(robot, THETA_TD, velocity, 1.0)
    impact = touchdown_impact(robot, q, v_minus, MU)
    with pytest.raises(InfeasibleError, match="theta="):
        plan_phase_a(robot, q, impact.v_plus, mu=MU)


def test_bad_settings_raise(robot):
    with pytest.raises(ControllerError, match="friction_margin=0"):
        PhaseAController(robot, friction_margin=0.0)
    with pytest.raises(ControllerError, match="handover_distance=-1"):
        PhaseAController(robot, handover_distance=-1.0)
    with pytest.raises(ControllerError, match="no plan yet"):
        _ = PhaseAController(robot).theta_eq


def test_balance_controller_is_zero_in_flight(robot):
    theta_eq = np.array([equilibrium_theta1(robot, 1.0), 1.0])
    balance = BalanceController(robot, theta_eq, StanceQP(robot))
    q = np.array([0.0, 0.5, *theta_eq])
    assert balance.torque(0.0, q, np.zeros(4), "flight") == 0.0


# ---------------------------------------------------------------- closed loop
def _report(name, controller, s):
    counts = {}
    for _, names in controller.active_log:
        for bound in names:
            counts[bound] = counts.get(bound, 0) + 1
    print(
        f"\n{name}: theta_eq = {np.degrees(controller.theta_eq)} deg, T_s = "
        f"{controller.plan.transition_time} s, bump {controller.plan.curve.bump:.4f} rad, settled "
        f"at {s['settle']:.3f} s (handover {controller.t_handover:.3f} s), lam_z - lam_min >= "
        f"{s['normal_margin']:.3f} N, max |lam_x|/lam_z = {s['friction_ratio']:.4f}, final "
        f"|x_G - x_O| = {abs(s['final'][0]):.2e} m, |thetadot| = {s['final'][1]:.2e} rad/s; "
        f"active QP bounds: {counts or 'none'}"
    )


def test_phase_a_nominal_to_the_papers_theta_eq(robot, nominal_to_paper_theta_eq):
    controller, _, s = nominal_to_paper_theta_eq
    _report("phase A nominal, theta2_eq = 112 deg", controller, s)
    assert controller.theta_eq[1] == PAPER_THETA2_EQ
    assert math.degrees(controller.theta_eq[0]) == pytest.approx(70.55, abs=0.01)
    assert s["events"] == []
    assert s["settle"] <= T_A
    assert s["normal_margin"] >= -1e-7
    assert s["friction_ratio"] <= MU


def test_phase_a_nominal_reaches_and_holds_x_eq(robot, nominal):
    controller, _, s = nominal
    _report("phase A nominal, theta_eq free", controller, s)
    assert s["events"] == []
    assert s["t_end"] == pytest.approx(T_A + 1.0)
    assert s["settle"] <= T_A
    assert s["normal_margin"] >= -1e-7
    assert s["friction_ratio"] <= MU


def test_phase_a_disturbed_touchdowns(robot, touchdown):
    q_td, _, impact = touchdown
    rng = np.random.default_rng(2026)
    results = []
    for _ in range(20):
        q = q_td.copy()
        v = impact.v_plus.copy()
        q[2:] += np.radians(rng.uniform(-2.0, 2.0, size=2))
        v[2:] += rng.uniform(-0.2, 0.2, size=2)
        controller, _, s = _run_phase_a(robot, q, v, PAPER_THETA2_EQ)
        results.append((np.degrees(controller.theta_eq), s))
    reached = sum(1 for _, s in results if s["settle"] <= T_A and not s["events"])
    worst_normal = min(s["normal_margin"] for _, s in results)
    worst_ratio = max(s["friction_ratio"] for _, s in results)
    print(
        f"\ndisturbed, theta2_eq = 112 deg: {reached}/20 reached x_eq within T_a and held it; "
        f"lam_z - lam_min >= "
        f"{worst_normal:.3f} N, max |lam_x|/lam_z = {worst_ratio:.4f}; settling times "
        f"{np.round([s['settle'] for _, s in results], 3)} s"
    )
    assert reached >= 18
    assert worst_normal >= -1e-7
    assert worst_ratio <= MU
