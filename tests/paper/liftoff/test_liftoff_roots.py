"""Roots of the lift-off conditions (13) bracketed against the edges of their domain (issue 13).

The residual L - L_d of (13) is defined only where a lam_z = 0 state with a touchdown in
theta_td exists, and its physical roots sit next to the edges of that domain. The root finder
(:mod:`pinhop.paper.roots`) is tested on a synthetic residual, then against a dense scan of the real
one at offsets d over the feasible range (paper's target: phi_d = 60 deg, theta_td = (120, -30)
deg in the paper's sign of theta2, (120, +30) deg in ours), each root checked by physics
computed independently of the solver: Pinocchio's contact dynamics, the CoM line, and the
ballistic flight with the angular momentum conserved.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq

from pinhop.errors import PlanningError
from pinhop.paper.liftoff.conditions import ConditionSolver, LiftoffStates, solve_liftoff_conditions
from pinhop.paper.liftoff.plan import LiftoffSettings, evaluate_offset, physical_ranges
from pinhop.paper.liftoff.zero_dynamics import LiftoffTarget, ZeroDynamics, default_flight_planner
from pinhop.paper.roots import Condition, defined_intervals, find_roots
from pinhop.robot.model import load_acrobot

PHI_D = math.radians(60.0)
THETA_TD = (math.radians(120.0), math.radians(30.0))
TARGET = LiftoffTarget(PHI_D, THETA_TD)
OFFSETS = np.linspace(-0.26, 0.02, 8)  # [m] over the feasible range of both rules
DENSE_STEP = math.radians(0.05)
RULES = ("exact", "eq16")

# the synthetic residual: domain [E1, E2] and the sliver [E3, E4] beyond a gap (E2, E3); the
# gap's two edges and the sliver are narrower than a sampling cell; a root R1 next to the nan
# edge E1, a root R2 next to a pole P, a jump through no zero at J, a root R3 in the sliver
E1, E2, E3, E4 = 0.3, 2.69, 2.7, 2.71
R1, R2, P, J, R3 = E1 + 1e-4, 1.4, 1.4 + 2e-3, 2.0, 2.705
CONDITIONS = [
    Condition("below", lambda s: (s - E1,), lambda x: x[0] >= 0.0),
    Condition("gap", lambda s: (s - E2, s - E3), lambda x: x[0] <= 0.0 or x[1] >= 0.0),
    Condition("above", lambda s: (E4 - s,), lambda x: x[0] >= 0.0),
]


def _residual(s: float) -> float:
    if s < E1 or E2 < s < E3 or s > E4:
        return math.nan
    if s >= E3:
        return s - R3
    base = (s - R1) * (s - R2) / (s - P)
    return base if s < J else -base


def test_synthetic_roots_next_to_an_edge_and_a_pole_are_found_and_the_pole_rejected():
    step = math.radians(2.0)
    search = find_roots(_residual, CONDITIONS, -math.pi, math.pi, step)
    np.testing.assert_allclose(search.roots, [R1, R2, R3], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(sorted(s for s, _ in search.rejected), [P, J], atol=1e-12)
    assert all(abs(value) > 1.0 for _, value in search.rejected)
    ends = [(i.low, i.high, i.low_reason, i.high_reason) for i in search.intervals]
    assert [e[2:] for e in ends] == [("below", "gap"), ("gap", "above")]
    assert E3 - E2 < step and E4 - E3 < step
    np.testing.assert_allclose([e[:2] for e in ends], [(E1, E2), (E3, E4)], atol=1e-10)
    # the plain 1.5 deg grid the solver used before: the grid point below E1 is nan, so no
    # bracket of finite neighbours holds R1
    grid = np.linspace(-math.pi + 1e-3, math.pi - 1e-3, 241)
    values = np.array([_residual(s) for s in grid])
    brackets = np.flatnonzero(values[:-1] * values[1:] < 0.0)
    assert not any(grid[k] <= R1 <= grid[k + 1] for k in brackets)


def test_domain_scan_rejects_bad_ranges():
    with pytest.raises(PlanningError, match="search range"):
        defined_intervals(CONDITIONS, 1.0, 1.0, 0.1)
    with pytest.raises(PlanningError, match="step"):
        defined_intervals(CONDITIONS, 0.0, 1.0, 0.0)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def scans(robot):
    """Per (d, rule, branch): the solver, its search, and the roots of a dense scan of miss."""
    planner = default_flight_planner(robot, THETA_TD)
    rows = []
    for d in OFFSETS:
        for branch in (1, -1):
            states = LiftoffStates(ZeroDynamics(robot, float(d), PHI_D, branch), TARGET, planner)
            for rule in RULES:
                solver = ConditionSolver(states, rule)
                search = solver.search()
                dense = []
                for interval in search.intervals:
                    s = np.append(np.arange(interval.low, interval.high, DENSE_STEP), interval.high)
                    miss = np.array([solver.miss(x) for x in s])
                    for k in np.flatnonzero(miss[:-1] * miss[1:] < 0.0):
                        root = brentq(solver.miss, s[k], s[k + 1], xtol=1e-14)
                        if abs(solver.miss(root)) <= 1e-10:  # else a pole or a jump
                            dense.append(root)
                rows.append((float(d), rule, branch, solver, search, dense))
    return rows


def test_every_sign_change_of_a_dense_scan_is_a_solver_root(scans):
    print("\n   d [m]   rule  branch  roots theta2 [deg]   dense-scan roots")
    for d, rule, branch, _, search, dense in scans:
        if search.intervals:
            print(
                f"  {d:+.3f}  {rule:5s}  {branch:+d}  {np.degrees(search.roots).round(4)}  "
                f"{np.degrees(dense).round(4)}"
            )
        for root in dense:
            assert min(abs(root - r) for r in search.roots) < 1e-9, (d, rule, branch, root)
    assert sum(len(row[5]) for row in scans) >= len(OFFSETS) * len(RULES)


def test_domain_edges_are_where_a_condition_starts_to_fail(scans):
    for _, _, _, solver, search, _ in scans:
        for interval in search.intervals:
            for end, reason, outward in (
                (interval.low, interval.low_reason, -1.0),
                (interval.high, interval.high_reason, 1.0),
            ):
                assert solver.states.reason(end) is None
                if reason:
                    assert solver.states.reason(end + outward * 2e-10) == reason


def _independent_checks(robot, x, rule, planner):
    """lam_z, the CoM line, the ballistic landing time and theta1(t_f), not from the solver."""
    model, data = robot.model, robot.model.createData()
    q, v = x.q, x.v
    foot_jacobian = np.hstack([np.eye(2), np.zeros((2, 2))])

    def contact(tau):  # Pinocchio's contact dynamics with the foot pinned
        a = pin.forwardDynamics(
            model, data, q, v, np.array([0.0, 0.0, 0.0, tau]), foot_jacobian, np.zeros(2)
        )
        lam = data.lambda_c.copy()
        pin.centerOfMass(model, data, q, v, a)
        return lam, data.com[0][[0, 2]], data.vcom[0][[0, 2]], data.acom[0][[0, 2]]

    def elevation_acceleration(tau):
        _, r, rd, rdd = contact(tau)
        r = r - np.array([x.d, 0.0])
        rate = (r[0] * rd[1] - r[1] * rd[0]) / (r @ r)
        return (r[0] * rdd[1] - r[1] * rdd[0]) / (r @ r) - 2.0 * rate * (r @ rd) / (r @ r)

    free, unit = (
        elevation_acceleration(0.0),
        elevation_acceleration(1.0) - elevation_acceleration(0.0),
    )
    tau = -free / unit  # the output-zeroing torque of (11): phi'' = 0
    lam, com, vcom, _ = contact(tau)
    weight = robot.weight
    assert abs(lam[1]) < 1e-9 * weight
    assert abs(tau - x.torque) < 1e-7 * max(1.0, abs(tau))
    r = com - np.array([x.d, 0.0])
    assert abs(math.atan2(r[1], r[0]) - PHI_D) < 1e-10  # CoM on the line l at phi_d
    assert vcom[1] > 0.0 and abs(math.atan2(vcom[1], vcom[0]) - PHI_D) < 1e-9
    # ballistic landing: the CoM height of the foot-on-ground posture theta_td at t_f
    g = -float(model.gravity.linear[2])
    q_td = np.array([0.0, 0.0, *THETA_TD])
    height = float(pin.centerOfMass(model, data, q_td)[2])
    t_f = (vcom[1] + math.sqrt(vcom[1] ** 2 - 2.0 * g * (height - com[1]))) / g
    assert x.t_f == pytest.approx(t_f, rel=1e-10)
    momentum = robot.angular_momentum(q, v)

    def k(theta2):  # K1, K2 of eq. (7) from Pinocchio's centroidal momentum
        qk = np.array([0.0, 0.0, 0.0, theta2])
        return (
            robot.angular_momentum(qk, np.array([0.0, 0.0, 1.0, 0.0])),
            robot.angular_momentum(qk, np.array([0.0, 0.0, 0.0, 1.0])),
        )

    if rule == "exact":  # theta2 on the planner's nominal path, L conserved
        path = planner.nominal_path(0.0, q, v, t_f)

        def rate(t, y):
            theta2, theta2_dot, _ = path.evaluate(t)
            k1, k2 = k(float(theta2))
            return [(momentum - k2 * float(theta2_dot)) / k1]

        sol = solve_ivp(rate, (0.0, t_f), [q[2]], method="DOP853", rtol=1e-12, atol=1e-12)
        theta1_td = float(sol.y[0, -1])
    else:  # (16) is exact for theta2 jumping to theta2_td at lift-off, then held
        jump, _ = quad(lambda s: -k(s)[1] / k(s)[0], q[3], THETA_TD[1], epsabs=1e-13)
        theta1_td = q[2] + jump + momentum * t_f / k(THETA_TD[1])[0]
    assert theta1_td == pytest.approx(THETA_TD[0], abs=1e-8)


def test_each_root_meets_13_by_independent_physics(robot, scans):
    planner = default_flight_planner(robot, THETA_TD)
    checked = 0
    for _, rule, _, solver, search, _ in scans:
        for root in search.roots:
            x = solver.solution(root)
            _independent_checks(robot, x, rule, planner)
            checked += 1
    assert checked >= len(OFFSETS) * len(RULES)


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("d", [0.0, -0.1])
def test_the_issue_offsets_have_a_physical_solution(robot, d, rule):
    """d = 0 and -0.1 m: the roots the 1.5 deg grid missed (issue 13)."""
    [x] = solve_liftoff_conditions(robot, TARGET, d, momentum_rule=rule)
    print(
        f"\n  d = {d:+.2f} m, {rule}: theta = {np.degrees(x.q[2:]).round(4)} deg, "
        f"theta2dot = {x.v[3]:.4f} rad/s, t_f = {x.t_f:.4f} s, L_d = {x.desired_momentum:.4f}"
    )
    assert x.fault == "" and x.branch == 1
    assert x.momentum == pytest.approx(x.desired_momentum, abs=1e-10)


@pytest.mark.parametrize(("rule", "low", "high"), [("exact", -0.27, 0.03), ("eq16", -0.27, 0.06)])
def test_ends_of_the_physical_range_and_what_stops_them(robot, rule, low, high):
    """The 1 cm d-scan's range (examples/liftoff.py, benchmarks/liftoff.py), end by end."""
    planner = default_flight_planner(robot, THETA_TD)
    settings = LiftoffSettings(momentum_rule=rule)
    points = [
        evaluate_offset(robot, TARGET, d, planner, settings)
        for d in (low - 0.01, low, high, high + 0.01)
    ]
    [span] = physical_ranges(points)
    print(f"\n  {rule}: [{span.low:+.2f}, {span.high:+.2f}] m; {span.low_stop}; {span.high_stop}")
    assert (span.low, span.high) == (low, high)
    below, above = points[0], points[3]
    assert below.limit == "lam_z_rising" and above.limit == "no solution"
    # below: the root has crossed the singular set L_g L_f h = 0, lam_z now rises through 0
    [root] = below.roots
    assert root.decoupling * points[1].liftoff.decoupling < 0.0 and root.normal_force_rate > 0.0
    assert span.low_stop == "lam_z rising through 0, past the singular set L_g L_f h = 0"
    # above: the last root sits next to the touchdown edge, where the foot meets the ground rising
    assert points[2].liftoff.edge == "touchdown" and points[2].liftoff.edge_distance < 0.01
    assert span.high_stop.startswith("no root") and "touchdown" in span.high_stop
