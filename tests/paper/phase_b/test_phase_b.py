"""Phase B (section 5.2.1): the planner from x_eq to x_pl and its closed loop, in the real
Pinocchio simulation.

Until the lift-off plan delivers a reachable U_dC, the take-off target is a stand-in arc: states
of the lift-off zero dynamics (h_lo = 0 for phi_d = 60 deg, the CoM moving up the line) around a
point with rates of about 0.6 and 3.3 rad/s, integrated with the library's output zeroing.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from pinhop.contact.laws import stance_dynamics
from pinhop.errors import ControllerError, PlanningError
from pinhop.paper.outputs import (
    ComElevationOutput,
    LinearOutput,
    PolynomialReference,
    output_zeroing_torque,
)
from pinhop.paper.phase_b.controller import PhaseBController
from pinhop.paper.phase_b.plan import plan_phase_b
from pinhop.paper.phase_b.shooting import (
    ReducedStance,
    TakeoffPoint,
    paper_reference_rate,
    reference_coefficients,
)
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate

PHI_D = math.radians(60.0)
D_STANDIN = -0.376  # [m] ground point of the stand-in lift-off line
THETA2_STANDIN = 0.7016  # [rad]
SPEED_STANDIN = 3.35  # [rad/s] |thetadot| at the stand-in point
ARC_LENGTH = 0.04  # [s] of lift-off zero dynamics before the stand-in point
MU = 1.0


class StandinArc:
    """Lift-off zero dynamics (h_lo = 0) integrated backward from a point on the 60 deg line.

    The arc parameter u is the time left until the stand-in point [s], as in the lift-off
    plan's U_dC.
    """

    def __init__(self, robot):
        output = ComElevationOutput(robot, D_STANDIN, PHI_D)
        q = np.array([0.0, 0.0, 0.0, THETA2_STANDIN])

        def miss(theta1):
            q[2] = theta1
            return output.value(q, 0.0)

        q[2] = brentq(miss, 0.8, 1.6, xtol=1e-14)
        grad = output.jacobian(q, 0.0)
        tangent = np.array([0.0, 0.0, -grad[3], grad[2]])
        tangent *= SPEED_STANDIN / np.linalg.norm(tangent)
        if (robot.com_jacobian(q) @ tangent)[1] < 0.0:
            tangent = -tangent

        def rhs(u, y):
            tau = output_zeroing_torque(robot, output, y[:4], y[4:], 0.0, "stance")
            return -np.concatenate([y[4:], stance_dynamics(robot, y[:4], y[4:], tau).a])

        self.sol = solve_ivp(
            rhs,
            (0.0, ARC_LENGTH),
            np.concatenate([q, tangent]),
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
            dense_output=True,
        ).sol
        self.output = output

    @property
    def range(self):
        return (0.0, ARC_LENGTH)

    def state(self, u):
        y = self.sol(u)
        return y[:4].copy(), y[4:].copy()


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def arc(robot):
    return StandinArc(robot)


@pytest.fixture(scope="module")
def plan(robot, arc):
    # the default first seed (the paper's a = -2.65 in our convention) does not converge here
    result = plan_phase_b(robot, arc, mu=MU, seeds=((-1.0, 1.4), (-2.65, 1.4)))
    print(
        f"\nphase B plan: J = {result.cost:.3e}, x_g(-T_b) = {result.com_offset:.2e} m, "
        f"|thetadot(-T_b)| = {result.rate_residual:.2e} rad/s, P = {result.penalty:.2e}, node "
        f"defect {result.max_defect:.1e}, one-piece backward J {result.single_shooting_cost:.1e}; "
        f"a = {result.a:.4f}, T_b = {result.t_b:.4f} s, s(t) coefficients "
        f"{np.array2string(result.coefficients, precision=4)}, theta_eq = "
        f"{np.array2string(np.degrees(result.theta_eq), precision=3)} deg, x_pl at u = "
        f"{result.arc_parameter:.4f} s; {result.iterations} iterations, {result.evaluations} "
        f"evaluations, {result.planning_time:.1f} s; starts {result.starts}; min lam_z = "
        f"{result.min_normal_force:.3f} N, max |lam_x|/lam_z = {result.max_friction_ratio:.3f}, "
        f"max |tau| = {np.abs(result.tau).max():.2f} N m"
    )
    return result


@pytest.fixture(scope="module")
def controller(robot, plan):
    return PhaseBController(robot, plan)


@pytest.fixture(scope="module")
def nominal(robot, plan, controller):
    return simulate(robot, controller, plan.q_eq, np.zeros(4), plan.t_b, phase="stance", mu=MU)


def contact_forces(robot, controller, traj, step=1e-3):
    """lam (N, 2) on the dense output sampled every ``step`` [s], with the controller's torque."""
    ts = np.append(np.arange(0.0, traj.t_end, step), traj.t_end)
    qs, vs = traj.sample(ts)
    lam = []
    for t, q, v in zip(ts, qs, vs, strict=True):
        limit = robot.torque_limit
        tau = float(np.clip(controller.torque(t, q, v, "stance"), -limit, limit))
        lam.append(stance_dynamics(robot, q, v, tau).lam)
    return np.array(lam)


def test_reference_meets_take_off_and_rest():
    rng = np.random.default_rng(3)
    for _ in range(20):
        sigma, sigma_dot, t_b = rng.normal(), rng.normal(0.0, 3.0), rng.uniform(0.5, 3.0)
        free = rng.normal(0.0, 5.0, rng.integers(1, 5))
        ref = PolynomialReference(reference_coefficients(sigma, sigma_dot, t_b, free))
        s0, s0_dot, _ = ref(0.0)
        _, rest_dot, rest_ddot = ref(-t_b)
        assert s0 == pytest.approx(sigma, abs=1e-12)
        assert s0_dot == pytest.approx(sigma_dot, abs=1e-12)
        assert abs(rest_dot) < 1e-10 and abs(rest_ddot) < 1e-9


def test_paper_reference_cannot_end_at_rest():
    # the printed s(t) = 1.1 + 1.9 t + 0.6 t^2 - 1.1 t^4 + 0.6 t^5 at t = -T_b = -1.4 s
    assert paper_reference_rate() == pytest.approx(23.8, abs=0.05)


def test_reduced_dynamics_match_output_zeroing(robot):
    rng = np.random.default_rng(5)
    reduced = ReducedStance(robot)
    for _ in range(20):
        a = rng.uniform(-2.5, 2.5)
        coefficients = rng.normal(0.0, 1.0, 6)
        reduced.set_output(a, coefficients)
        output = LinearOutput(a, PolynomialReference(coefficients))
        t, theta1, theta1_dot = rng.uniform(-1.0, 0.0), rng.uniform(0.5, 2.5), rng.normal()
        acc = reduced.evaluate(t, theta1, theta1_dot)
        tau, lam_x, lam_z = reduced.forces(*acc)
        q, v = reduced.q.copy(), reduced.v.copy()
        assert output.value(q, t) == pytest.approx(0.0, abs=1e-12)
        expected_tau = output_zeroing_torque(robot, output, q, v, t, "stance")
        expected = stance_dynamics(robot, q, v, expected_tau)
        assert tau == pytest.approx(expected_tau, rel=1e-9, abs=1e-9)
        np.testing.assert_allclose(acc, expected.a[2:], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose((lam_x, lam_z), expected.lam, rtol=1e-9, atol=1e-9)


def test_standin_arc_is_on_the_liftoff_manifold(robot, arc):
    for u in np.linspace(*arc.range, 5):
        q, v = arc.state(u)
        assert abs(arc.output.value(q, 0.0)) < 1e-8
        assert abs(arc.output.jacobian(q, 0.0) @ v) < 1e-8
        assert robot.com_velocity(q, v)[1] > 0.0  # moving up the line
        assert 0.5 < np.linalg.norm(v[2:]) < 4.0


def test_plan_ends_at_rest_with_the_com_above_the_foot(robot, arc, plan):
    assert plan.cost < 1e-6
    assert abs(plan.com_offset) < 1e-6
    assert plan.rate_residual < 1e-6
    assert plan.penalty == 0.0
    assert plan.max_defect < 1e-8
    assert plan.single_shooting_cost < 1e-6
    assert arc.range[0] <= plan.arc_parameter <= arc.range[1]
    q_pl, v_pl = arc.state(plan.arc_parameter)
    np.testing.assert_allclose(plan.q[-1], q_pl, atol=1e-12)
    np.testing.assert_allclose(plan.v[-1], v_pl, atol=1e-12)
    # h_tdb is zero along the verified backward integration
    output = plan.output()
    h = [output.value(q, t) for t, q in zip(plan.t, plan.q, strict=True)]
    assert np.max(np.abs(h)) < 1e-8
    # x_eq is an equilibrium: at rest under the balance torque G2
    gravity = robot.gravity(plan.q_eq)
    assert abs(gravity[2]) < 1e-5
    assert abs(plan.tau[0] - gravity[3]) < 1e-4


def test_plan_keeps_contact_friction_and_torque(robot, plan):
    weight = robot.total_mass * 9.81
    assert plan.lambda_min == pytest.approx(0.05 * weight)
    assert np.diff(plan.t).max() <= 1e-3 + 1e-12
    assert plan.min_normal_force >= plan.lambda_min
    assert plan.max_friction_ratio <= MU
    assert np.abs(plan.tau).max() <= robot.torque_limit


def test_closed_loop_reaches_x_pl(robot, plan, controller, nominal):
    assert nominal.events == []
    assert nominal.t_end == pytest.approx(plan.t_b)
    q_end, v_end = nominal.sample(plan.t_b)
    angle_error = np.abs(q_end[2:] - plan.q_pl[2:]).max()
    rate_error = np.abs(v_end[2:] - plan.v_pl[2:]).max()
    print(
        f"\nnominal closed loop: |dtheta| = {angle_error:.2e} rad, |dthetadot| = {rate_error:.2e}"
    )
    assert angle_error < 1e-4
    assert rate_error < 1e-3
    lam = contact_forces(robot, controller, nominal)
    print(
        f"min lam_z = {lam[:, 1].min():.3f} N (bound {plan.lambda_min:.3f} N), max |lam_x|/lam_z"
        f" = {np.max(np.abs(lam[:, 0]) / lam[:, 1]):.3f}; QP iterations median "
        f"{np.median(controller.qp_iterations):.0f}, max {max(controller.qp_iterations)}"
    )
    assert lam[:, 1].min() >= plan.lambda_min
    assert np.all(np.abs(lam[:, 0]) <= MU * lam[:, 1])


def test_transversal_correction_reduces_the_error_from_a_disturbed_equilibrium(robot, plan):
    q0 = plan.q_eq.copy()
    q0[2:] += np.radians([0.05, -0.05])
    v0 = np.array([0.0, 0.0, 1e-3, -1e-3])
    errors = {}
    for name, weight in (("corrected", 1.0), ("output only", 1e12)):
        controller = PhaseBController(robot, plan, torque_weight=weight)
        traj = simulate(robot, controller, q0, v0, plan.t_b, phase="stance", mu=MU)
        assert traj.events == []
        q_end, _ = traj.sample(plan.t_b)
        errors[name] = np.abs(q_end[2:] - plan.q_pl[2:]).max()
        lam = contact_forces(robot, controller, traj)
        assert lam[:, 1].min() >= plan.lambda_min
        assert np.all(np.abs(lam[:, 0]) <= MU * lam[:, 1])
    print(f"\nfrom x_eq + (0.05 deg, 1e-3 rad/s): |dtheta(x_pl)| {errors}")
    assert errors["corrected"] < 0.5 * errors["output only"]


def test_qp_keeps_contact_and_cone_from_a_large_disturbance(robot, plan):
    # phase A's acceptance bounds: posture within 0.5 deg, rates within 1e-2 rad/s
    q0 = plan.q_eq.copy()
    q0[2:] += np.radians([0.5, -0.5])
    v0 = np.array([0.0, 0.0, 1e-2, -1e-2])
    controller = PhaseBController(robot, plan)
    traj = simulate(robot, controller, q0, v0, plan.t_b, phase="stance", mu=MU)
    assert traj.events == []
    q_end, v_end = traj.sample(plan.t_b)
    lam = contact_forces(robot, controller, traj)
    print(
        f"\nfrom x_eq + (0.5 deg, 1e-2 rad/s): |dtheta(x_pl)| = "
        f"{np.degrees(np.abs(q_end[2:] - plan.q_pl[2:]).max()):.3f} deg, |dthetadot| = "
        f"{np.abs(v_end[2:] - plan.v_pl[2:]).max():.3f} rad/s; QP bounds active at "
        f"{len(controller.active_log)} evaluations, e.g. {controller.active_log[:1]}"
    )
    assert lam[:, 1].min() >= plan.lambda_min
    assert np.all(np.abs(lam[:, 0]) <= MU * lam[:, 1])


def test_controller_hands_over_after_t_b(robot, plan):
    class Successor:
        def __init__(self):
            self.events = []

        def torque(self, t, q, v, phase):
            return 1.25

        def on_event(self, event):
            self.events.append(event)

    successor = Successor()
    controller = PhaseBController(robot, plan, then=successor)
    q, v = plan.q_pl, plan.v_pl
    assert controller.torque(plan.t_b + 0.01, q, v, "stance") == 1.25
    assert controller.torque(0.1, q, v, "flight") == 1.25
    controller.on_event("liftoff")
    assert successor.events == ["liftoff"]
    with pytest.raises(ControllerError, match="pass then"):
        PhaseBController(robot, plan).torque(0.1, q, v, "flight")


def test_bad_settings_and_unreachable_targets_raise(robot, arc):
    q, v = arc.state(0.0)
    with pytest.raises(PlanningError, match="mu="):
        plan_phase_b(robot, (q, v), mu=0.0)
    with pytest.raises(PlanningError, match="degree="):
        plan_phase_b(robot, (q, v), degree=3)
    with pytest.raises(PlanningError, match="lambda_min="):
        plan_phase_b(robot, TakeoffPoint(q, v), lambda_min=-1.0)
    with pytest.raises(PlanningError, match="expected a take-off arc"):
        plan_phase_b(robot, q)
    lifted = q + np.array([0.0, 0.1, 0.0, 0.0])
    with pytest.raises(PlanningError, match="stance state"):
        plan_phase_b(robot, (lifted, v))
    fast = q.copy(), 10.0 * v  # 33 rad/s: no rest point within the bounds
    with pytest.raises(PlanningError, match="did not converge"):
        plan_phase_b(robot, fast, seeds=((-1.0, 1.4),), max_nfev=3)
