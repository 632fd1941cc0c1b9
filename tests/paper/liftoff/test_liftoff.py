"""Stance lift-off (paper section 3): zero dynamics, lift-off conditions, d_C, U_dC, closed loop.

The nominal target is the paper's: phi_d = 60 deg and theta_td = (120 deg, -30 deg) in the
paper's sign of theta2, (120 deg, +30 deg) in ours. The fixed-d lift-off needs about 30-70 N m
on U_d (see test_a_20_n_m_elbow_is_too_small); the tests use the default robot (80 N m elbow).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pinhop.contact.laws import stance_dynamics
from pinhop.errors import InfeasibleError
from pinhop.paper.analysis import liftoff_outcome, perturbed_starts, stance_friction
from pinhop.paper.flight.planner import exact_momentum
from pinhop.paper.liftoff.conditions import solve_liftoff_conditions
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import ARC_STOPS, LiftoffSettings, plan_liftoff
from pinhop.paper.liftoff.stance import stance_terms
from pinhop.paper.liftoff.zero_dynamics import (
    LiftoffTarget,
    ZeroDynamics,
    check_touchdown_posture,
    default_flight_planner,
)
from pinhop.paper.outputs import ComElevationOutput, lie_derivatives
from pinhop.robot.model import AcrobotParams, load_acrobot
from pinhop.sim.simulate import simulate

PHI_D = math.radians(60.0)
THETA_TD = (math.radians(120.0), math.radians(30.0))
DS = np.linspace(-0.4, 0.2, 13)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def plan(robot):
    return plan_liftoff(robot, PHI_D, THETA_TD, ds=DS)


@pytest.fixture(scope="module")
def nominal(robot, plan):
    controller = LiftoffController(robot, plan, replan=False)
    q0, v0 = plan.arc.start
    trajectory = simulate(
        robot, controller, q0, v0, t_end=plan.arc.duration + plan.t_f + 0.05, mu=math.inf
    )
    return controller, trajectory


def _first_stance(trajectory):
    liftoff = trajectory.events_of("liftoff")[0]
    mask = trajectory.t <= liftoff.t
    return liftoff, mask


def test_plan_reports_d_c_and_its_limit(plan):
    feasible = [p for p in plan.sweep if p.feasible]
    print("\n   d [m]   t_f [s]  peak |c_lo| [N m]  min |LgLfh|  limit")
    for p in plan.sweep:
        if p.liftoff is not None:
            print(
                f"  {p.d:+.3f}  {p.t_f:.4f}  {p.peak_torque:8.2f}  {p.min_decoupling:.4f}  "
                f"{p.limit or 'feasible'}"
            )
    x = plan.liftoff
    print(
        f"  d_C = {plan.d:.4f} m ({plan.limit}), t_f = {plan.t_f:.4f} s, "
        f"L_d = {plan.desired_momentum:.4f} (eq. (16): {x.momentum_eq16:.4f}) kg m^2/s, "
        f"x_lo = {np.degrees(x.q[2:])} deg, {x.v[2:]} rad/s, c_lo = {x.torque:.2f} N m"
    )
    assert feasible
    assert all(plan.t_f >= p.t_f - 1e-9 for p in feasible)
    assert plan.limit in (
        "interior",
        "singular",
        "torque",
        "no solution",
        "ground",
        "lam_z_rising",
        "edge of the searched range",
    )
    assert abs(x.decoupling) >= plan.settings.min_decoupling - 1e-6


def test_liftoff_state_solves_conditions_13(robot, plan):
    x = plan.liftoff
    zd = plan.zero_dynamics
    chi = zd.chi(x.q, x.v)
    _, lam, _ = zd.zeroing(x.q, x.v)
    planner = default_flight_planner(robot, THETA_TD)
    assert abs(chi[0]) < 1e-10 and abs(chi[1]) < 1e-9  # xi = 0
    assert abs(lam[1]) < 1e-8 * zd.weight  # lam_z = 0 under c_lo
    assert abs(x.momentum - exact_momentum(robot, x.q, x.v, THETA_TD, planner)) < 1e-9
    assert x.com_velocity[1] > 0.0 and abs(x.direction - PHI_D) < 1e-9
    assert x.normal_force_rate < 0.0 and x.min_height > 0.0
    # at lam_z = 0 the ground only pushes sideways: lam_x = -m g cot(phi_d)
    assert lam[0] == pytest.approx(-zd.weight / math.tan(PHI_D), rel=1e-7)


def test_eq16_rule_gives_its_own_solution(robot, plan):
    [x] = [
        s
        for s in solve_liftoff_conditions(robot, plan.target, plan.d, momentum_rule="eq16")
        if s.branch == plan.liftoff.branch
    ]
    assert x.momentum == pytest.approx(x.momentum_eq16, abs=1e-9)
    print(f"\n  at d_C: L_d exact {plan.desired_momentum:.4f}, (16) {x.momentum_eq16:.4f}")


def test_arc_is_on_the_output_manifold_and_reaches_x_lo(plan):
    arc = plan.arc
    low, high = arc.range
    assert low == 0.0 and high == arc.duration > 0.02
    assert arc.stop in ARC_STOPS
    for u in np.linspace(low, high, 7):
        q, v = arc.state(u)
        chi = plan.zero_dynamics.chi(q, v)
        assert abs(chi[0]) < 1e-9 and abs(chi[1]) < 1e-7
    q, v = arc.state(0.0)
    np.testing.assert_allclose(q, plan.liftoff.q, atol=1e-9)
    np.testing.assert_allclose(v, plan.liftoff.v, atol=1e-7)
    profile = arc.profile(50)
    assert np.all(profile["lam"][1:, 1] > 0.0)
    print(
        f"\n  U_dC: {arc.duration:.4f} s before lift-off, stopped by {arc.stop!r}; "
        f"start {np.degrees(arc.start[0][2:])} deg, {arc.start[1][2:]} rad/s"
    )


def test_zero_dynamics_form_and_equilibria(robot):
    """beta = alpha', gamma = m g x_com; equilibria typed by the linearisation of (12)."""
    print("\n  d [m]  branch  equilibria (theta2 [deg], type)")
    for d in (-0.5, -0.4, -0.3, -0.2, 0.0, 0.15, -0.7):
        for branch in (1, -1):
            zd = ZeroDynamics(robot, d, PHI_D, branch)
            found = zd.equilibria()
            print(
                f"  {d:+.2f}  {branch:+d}  {[(round(math.degrees(e.s), 2), e.kind) for e in found]}"
            )
            for e in found:
                assert abs(robot.com(e.q)[0]) < 1e-9  # CoM above the foot
                eps = 1e-6
                jac = np.column_stack(
                    [
                        (
                            zd.rhs(0, np.array([e.s + eps, 0.0]))
                            - zd.rhs(0, np.array([e.s - eps, 0.0]))
                        )
                        / (2 * eps),
                        (zd.rhs(0, np.array([e.s, eps])) - zd.rhs(0, np.array([e.s, -eps])))
                        / (2 * eps),
                    ]
                )
                eig = np.linalg.eigvals(jac)
                real = bool(np.all(np.abs(eig.imag) < 1e-6 * np.abs(eig).max()))
                assert real == (e.kind == "saddle")
                assert np.abs(eig).max() == pytest.approx(e.rate, rel=1e-5)
    zd = ZeroDynamics(robot, -0.2, PHI_D, 1)
    for s in (-2.5, -1.9, 0.7):
        eps = 1e-6
        slope = (zd.alpha(s + eps) - zd.alpha(s - eps)) / (2 * eps)
        assert zd.beta(s) == pytest.approx(slope, rel=1e-6, abs=1e-9)
        q = zd.configuration(s)
        assert zd.gamma(s) == pytest.approx(zd.weight * robot.com(q)[0], rel=1e-12)


def test_closed_loop_stays_on_line_with_conserved_quantity(robot, plan, nominal):
    """|xi| < 1e-8, E constant to 1e-8 (relative), CoM on the line l to 1e-8 m."""
    _, trajectory = nominal
    _, mask = _first_stance(trajectory)
    zd = plan.zero_dynamics
    s_ref = float(plan.liftoff.q[3])
    q_all, v_all = trajectory.q[mask], trajectory.v[mask]
    chi = np.array([zd.chi(q, v) for q, v in zip(q_all, v_all, strict=True)])
    assert np.abs(chi[:, :2]).max() < 1e-8
    normal = np.array([-math.sin(PHI_D), math.cos(PHI_D)])
    distance = [(robot.com(q) - q[:2] - (plan.d, 0.0)) @ normal for q in q_all]
    assert np.abs(distance).max() < 1e-8
    picks = np.linspace(0, len(q_all) - 1, 15).astype(int)
    invariant = np.array([zd.invariant(q_all[k], v_all[k], s_ref) for k in picks])
    spread = np.ptp(invariant) / np.abs(invariant).max()
    xi_max = np.abs(chi[:, :2]).max()
    print(f"\n  E = {invariant.mean():.6f} J, relative spread {spread:.2e}; |xi| max {xi_max:.2e}")
    assert spread < 1e-8


def test_nominal_liftoff_meets_a_b_and_hands_over_cleanly(robot, plan, nominal):
    controller, trajectory = nominal
    kinds = [e.kind for e in trajectory.events]
    assert "inconsistent_liftoff" not in kinds
    liftoff, mask = _first_stance(trajectory)
    assert kinds[0] == "liftoff"  # found by lam_z = 0, not by a timer
    assert abs(trajectory.lam[mask][-1, 1]) < 1e-6
    assert np.all(trajectory.lam[trajectory.t < liftoff.t - 1e-9, 1] > 0.0)
    velocity = robot.com_velocity(liftoff.q, liftoff.v)
    direction = math.degrees(math.atan2(velocity[1], velocity[0]))
    momentum = robot.angular_momentum(liftoff.q, liftoff.v)
    desired = exact_momentum(robot, liftoff.q, liftoff.v, THETA_TD, controller.planner)
    stance_tau = trajectory.tau[mask]
    assert not trajectory.tau_saturated[mask].any()
    assert np.abs(stance_tau).max() <= robot.torque_limit
    # the hand-over: the foot rises, clears 5 mm, no touchdown before the planned landing
    assert liftoff.info["foot_acceleration"][1] > 0.0
    touchdowns = trajectory.events_of("touchdown")
    assert touchdowns, kinds
    flight = (trajectory.t > liftoff.t) & (trajectory.t < touchdowns[0].t)
    clearance = trajectory.q[flight, 1].max()
    flight_time = touchdowns[0].t - liftoff.t
    print(
        f"\n  stance {liftoff.t:.4f} s from the start of U_dC; direction {direction:.5f} deg; "
        f"L = {momentum:.5f}, L_d = {desired:.5f} kg m^2/s; peak stance torque "
        f"{np.abs(stance_tau).max():.2f} N m; foot clearance {clearance:.3f} m; flight "
        f"{flight_time:.4f} s (planned {plan.t_f:.4f} s); touchdown at "
        f"{np.degrees(touchdowns[0].q[2:])} deg"
    )
    assert velocity[1] > 0.0 and abs(direction - 60.0) < 0.1
    assert abs(momentum - desired) < 0.005 * abs(desired)
    assert abs(momentum - plan.desired_momentum) < 0.005 * abs(plan.desired_momentum)
    assert clearance > 0.005
    assert flight_time == pytest.approx(plan.t_f, rel=1e-3)
    assert np.degrees(touchdowns[0].q[2:]) == pytest.approx(np.degrees(THETA_TD), abs=0.05)


def test_friction_needed_by_the_stance(robot, nominal):
    """Contact force on a fine grid of the dense output, with the controller's own torque."""
    controller, trajectory = nominal
    liftoff, _ = _first_stance(trajectory)
    friction = stance_friction(robot, controller, trajectory, liftoff.t)
    weight = robot.weight
    first_slip, lead = friction.lam_z_first_slip, friction.lead_first_slip
    print(
        f"\n  max |lam_x|/lam_z = {friction.max_ratio_loaded:.3f} while lam_z >= 5% of the weight; "
        f"mu = 1 would first slip at lam_z = {first_slip:.3f} N "
        f"({first_slip / weight:.3f} of the weight), {lead:.2e} s before lift-off"
    )
    # lam_x -> -m g cot(phi_d) while lam_z -> 0: just before lift-off no finite mu suffices
    assert first_slip > 0.0  # nan (no slip at all) fails too
    assert friction.max_ratio_loaded > 1.0
    assert friction.lam_x_at_liftoff == pytest.approx(-weight / math.tan(PHI_D), rel=1e-3)


def test_a_20_n_m_elbow_is_too_small():
    robot = load_acrobot(params=AcrobotParams(torque_limit=20.0))
    with pytest.raises(InfeasibleError, match=r"need \|c_lo\| up to"):
        plan_liftoff(robot, PHI_D, THETA_TD, ds=DS)


@pytest.mark.parametrize(
    ("phi_d", "theta_td", "match"),
    [
        (0.0, THETA_TD, "phi_d"),
        (math.radians(185.0), THETA_TD, "phi_d"),
        (PHI_D, (math.radians(-30.0), 0.0), "lowest point"),
    ],
)
def test_infeasible_targets_raise(robot, phi_d, theta_td, match):
    with pytest.raises(InfeasibleError, match=match):
        plan_liftoff(robot, phi_d, theta_td, ds=DS)


def test_no_liftoff_anywhere_raises(robot):
    with pytest.raises(InfeasibleError, match="no d in"):
        plan_liftoff(robot, PHI_D, THETA_TD, ds=np.linspace(0.3, 0.5, 3))
    check_touchdown_posture(robot, THETA_TD)
    assert LiftoffTarget(PHI_D, THETA_TD).phi_d == PHI_D
    assert LiftoffSettings().momentum_rule == "exact"


def test_canonical_form_10_matches_the_simulated_stance(robot, plan):
    """chi' of (9)-(10) against central differences of chi along the Pinocchio stance."""
    zd = plan.zero_dynamics
    q0, v0 = plan.arc.state(0.5 * plan.arc.duration)
    v0 = v0 + np.array([0.0, 0.0, 0.3, -0.2])  # off the manifold: xi != 0
    tau = 7.0
    step = 1e-3

    def rhs(_t, x):
        return np.concatenate([x[4:], stance_dynamics(robot, x[:4], x[4:], tau).a])

    chis = {}
    for sign in (1, -1):
        sol = solve_ivp(
            rhs,
            (0.0, 2 * sign * step),
            np.concatenate([q0, v0]),
            method="DOP853",
            t_eval=[sign * step, 2 * sign * step],
            rtol=1e-13,
            atol=1e-13,
        )
        for k, x in enumerate(sol.y.T, start=1):
            chis[sign * k] = zd.chi(x[:4], x[4:])
    rate = (-chis[2] + 8 * chis[1] - 8 * chis[-1] + chis[-2]) / (12 * step)
    chi = zd.chi(q0, v0)
    b, a, zeta = zd.canonical_form(q0, v0)
    expected = np.array([chi[1], b + a * tau, *zeta])
    np.testing.assert_allclose(rate, expected, rtol=1e-6, atol=1e-8)
    assert zeta[1] == pytest.approx(-zd.gamma_at(q0))  # eta2' = -G1: no torque in eta


def _liftoff_outcome(robot, controller, trajectory):
    """(direction error [deg], relative L error, clean) of the first lift-off, or None."""
    return liftoff_outcome(robot, trajectory, math.radians(60.0), THETA_TD, controller.planner)


PERTURBED = 5  # perturbed starts run here (benchmarks/liftoff.py runs all 20)


@pytest.fixture(scope="module")
def perturbed(robot, plan):
    rows = []
    for q0, v0 in perturbed_starts(*plan.arc.start, count=PERTURBED):
        controller = LiftoffController(robot, plan, replan=True)
        trajectory = simulate(
            robot, controller, q0, v0, t_end=0.6, mu=math.inf, stop_after=("touchdown",)
        )
        rows.append((controller, _liftoff_outcome(robot, controller, trajectory)))
    return rows


def _meets(outcome):
    return outcome is not None and outcome[2] and abs(outcome[0]) < 0.5 and abs(outcome[1]) < 0.02


def test_perturbed_starts(perturbed):
    """The first PERTURBED of the seeded perturbed starts, each within 0.5 deg and 2 % (the
    acceptance's 18 of all 20 is benchmarks/liftoff.py's: the 20 runs took 6-11 minutes of the
    suite)."""
    print("\n  start  re-planned: dir [deg]  L err [%]")
    for k, (_, outcome) in enumerate(perturbed):
        cell = (
            "   no clean lift-off   "
            if outcome is None
            else f"{outcome[0]:+9.3f}  {100 * outcome[1]:+8.2f}{'' if outcome[2] else ' !'}"
        )
        print(f"  {k:3d}   {cell}")
    hits = sum(_meets(outcome) for _, outcome in perturbed)
    print(f"  within 0.5 deg and 2 %: re-planned {hits}/{PERTURBED}")
    for controller, outcome in perturbed:  # the simulated lift-off is the predicted one
        shaping = controller.shaping
        if outcome is not None and math.isfinite(shaping.direction_error):
            assert outcome[0] == pytest.approx(math.degrees(shaping.direction_error), abs=1e-3)
            assert outcome[1] == pytest.approx(shaping.momentum_error, abs=1e-4)
    assert hits == PERTURBED


def test_replanned_nominal_start_keeps_the_plan(robot, plan):
    """From the nominal start the re-plan keeps d_C and no shaping (the plan already meets A, B)."""
    controller = LiftoffController(robot, plan)
    q0, v0 = plan.arc.start
    trajectory = simulate(robot, controller, q0, v0, t_end=plan.arc.duration + 0.05, mu=math.inf)
    outcome = _liftoff_outcome(robot, controller, trajectory)
    assert controller.d == pytest.approx(plan.d, abs=1e-9)
    assert np.abs(controller.shaping.law.coefficients).max() < 1e-9
    assert outcome is not None and outcome[2]
    assert abs(outcome[0]) < 0.1 and abs(outcome[1]) < 0.005


def test_stance_terms_match_the_output_and_contact_modules(robot, plan):
    """The controller's fast stance kernel against outputs.lie_derivatives and stance_dynamics."""
    data = robot.model.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q, v = plan.arc.state(rng.uniform(0.0, plan.arc.duration))
        v = v + np.concatenate([np.zeros(2), rng.uniform(-1.0, 1.0, 2)])
        d = plan.d + rng.uniform(-0.05, 0.05)
        terms = stance_terms(robot, data, q, v, d, PHI_D)
        lie = lie_derivatives(robot, ComElevationOutput(robot, d, PHI_D), q, v, 0.0, "stance")
        assert terms.h == pytest.approx(lie.h, abs=1e-12)
        assert terms.h_dot == pytest.approx(lie.Lf_h, rel=1e-10, abs=1e-12)
        assert terms.decoupling == pytest.approx(lie.LgLf_h, rel=1e-10)
        assert terms.zeroing == pytest.approx(-lie.Lf2_h / lie.LgLf_h, rel=1e-9)
        tau = rng.uniform(-20.0, 20.0)
        stance = stance_dynamics(robot, q, v, tau)
        lam = np.array(terms.lam0) + tau * np.array(terms.lam_b)
        np.testing.assert_allclose(lam, stance.lam, rtol=1e-10, atol=1e-10)
        accel = np.array(terms.a0) + tau * np.array(terms.b)
        np.testing.assert_allclose(accel, stance.a[2:], rtol=1e-10, atol=1e-10)
