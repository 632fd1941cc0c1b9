"""The lift-off conditions (13) solved for the lift-off state x_lo(d): the defined domain of L -
L_d on the constraint curve, its edges and roots (section 3.2; :mod:`pinhop.paper.liftoff.plan`
gives the whole derivation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from pinhop.errors import PlanningError
from pinhop.paper.flight.maps import NoTouchdownError, landing_time
from pinhop.paper.flight.planner import FlightPlanner, exact_momentum
from pinhop.paper.liftoff.zero_dynamics import (
    MOMENTUM_RULES,
    LiftoffTarget,
    ZeroDynamics,
    default_flight_planner,
    momentum_eq16,
)
from pinhop.paper.roots import Condition, RootSearch, find_roots
from pinhop.robot.model import Acrobot

__all__ = [
    "CONDITION_EDGES",
    "ConditionSolver",
    "LiftoffState",
    "LiftoffStates",
    "condition_roots",
    "solve_liftoff_conditions",
]


@dataclass(frozen=True)
class LiftoffState:
    """A solution x_lo of the lift-off conditions (13).

    Attributes:
        d: ground point offset [m].
        branch: inverse-kinematics branch.
        q: configuration (4,) at lift-off, foot at the origin.
        v: velocity (4,) at lift-off.
        t_f: flight time [s].
        momentum: angular momentum L about the CoM [kg m^2/s].
        desired_momentum: L_d of the rule the state was solved with [kg m^2/s] (= L).
        momentum_eq16: L_d of the paper's (16) at that state [kg m^2/s].
        torque: c_lo at lift-off [N m].
        decoupling: L_g L_f h_lo at lift-off.
        normal_force_rate: d lam_z / dt at lift-off along the zero dynamics [N/s] (< 0).
        min_height: lowest height of elbow and tip [m].
        com_velocity: CoM velocity (x, z) [m/s].
        edge: the edge of the domain of (13) nearest to this root along theta2 (one of
            :data:`CONDITION_EDGES`, "" for the end of the searched range): where the root
            goes when it stops existing as d moves.
        edge_distance: its distance from the root [rad].
    """

    d: float
    branch: int
    q: np.ndarray
    v: np.ndarray
    t_f: float
    momentum: float
    desired_momentum: float
    momentum_eq16: float
    torque: float
    decoupling: float
    normal_force_rate: float
    min_height: float
    com_velocity: np.ndarray
    edge: str = ""
    edge_distance: float = math.nan

    @property
    def direction(self) -> float:
        """atan2(zdot_com, xdot_com) [rad]."""
        return math.atan2(self.com_velocity[1], self.com_velocity[0])

    @property
    def fault(self) -> str:
        """What rules this root out, empty for a physical lift-off: "ground" (elbow or tip at
        or under the ground) or "lam_z_rising" (lam_z rises through 0: lam_z < 0 before)."""
        if self.min_height <= 0.0:
            return "ground"
        if self.normal_force_rate >= 0.0:
            return "lam_z_rising"
        return ""


CONDITION_EDGES = ("line", "lam_z", "touchdown")
"""Why (13) has no lift-off state at a theta2, in the order checked: no CoM point on the line l,
no state with lam_z = 0 and the CoM rising, no touchdown in theta_td (apex too low, or the foot
would meet the ground rising)."""

SCAN_STEP = math.radians(2.0)  # [rad] sampling of theta2: the domain's functions and L - L_d
ROOT_TOLERANCE = 1e-10  # [kg m^2/s] a sign change of L - L_d is a root only if |L - L_d| <= this


class _Sample(NamedTuple):
    """The domain functions of (13) at one theta2, and the lam_z = 0 state if there is one."""

    disc: float  # line discriminant [m^2]
    sigma: float  # line coordinate [m]
    lam_rest: float  # A * L_g L_f h_lo
    lam_unit: float  # B * L_g L_f h_lo
    touchdown: float  # +1 if a touchdown in theta_td exists, -1 if not
    q: np.ndarray
    v: np.ndarray
    t_f: float = math.nan  # landing time in theta_td [s]


class LiftoffStates:
    """The lam_z = 0 states of (13) along one branch, and the domain where they exist.

    At each s on the constraint curve lam_z = A + B sdot^2 = 0 fixes |sdot| where A/B < 0, and
    the sign is the one that moves the CoM up. The domain is a chain of
    :class:`pinhop.paper.roots.Condition` (``conditions``), each decided by the signs of continuous
    functions of s: "line" (the discriminant, then sigma > 0), "lam_z" (A D and B D have
    opposite signs, D = L_g L_f h_lo: A and B have poles on the singular set D = 0, A D and B D
    do not) and "touchdown" (a touchdown in theta_td exists). Samples are cached by s.

    Args:
        zd: zero dynamics of d, phi_d and the branch.
        target: phi_d and theta_td.
        planner: flight planner (its maps).
    """

    def __init__(self, zd: ZeroDynamics, target: LiftoffTarget, planner: FlightPlanner) -> None:
        self.zd, self.target, self.planner = zd, target, planner
        self._cache: dict[float, _Sample] = {}
        self.conditions = [
            Condition("line", lambda s: (self.sample(s).disc,), lambda x: x[0] >= 0.0),
            Condition("line", lambda s: (self.sample(s).sigma,), lambda x: x[0] > 0.0),
            Condition(
                "lam_z",
                lambda s: (self.sample(s).lam_rest, self.sample(s).lam_unit),
                lambda x: (x[0] > 0.0) != (x[1] > 0.0) and x[0] != 0.0 and x[1] != 0.0,
            ),
            Condition("touchdown", lambda s: (self.sample(s).touchdown,), lambda x: x[0] > 0.0),
        ]

    def sample(self, s: float) -> _Sample:
        """The domain functions at theta2 = s (nan past the first that fails), cached."""
        if s in self._cache:
            return self._cache[s]
        zd, none, nan = self.zd, np.empty(0), math.nan
        disc = zd.line_discriminant(s)
        sigma = zd.line_root(disc) if disc >= 0.0 else nan
        result = _Sample(disc, sigma, nan, nan, nan, none, none)
        if sigma > 0.0:
            q = zd.configuration(s)
            tangent = zd.tangent(q)
            rest, unit, decoupling = zd.normal_force_at(q, tangent)
            result = _Sample(disc, sigma, rest * decoupling, unit * decoupling, nan, none, none)
            if unit != 0.0 and rest / unit < 0.0:
                v = tangent * math.sqrt(-rest / unit)
                if zd.robot.com_velocity(q, v)[1] < 0.0:
                    v = -v
                try:
                    maps = self.planner.maps
                    t_f = landing_time(zd.robot, q, v, self.target.theta_td, 0.0, maps)
                    touchdown = 1.0
                except NoTouchdownError:
                    t_f, touchdown = nan, -1.0
                result = result._replace(touchdown=touchdown, q=q, v=v, t_f=t_f)
        self._cache[s] = result
        return result

    def reason(self, s: float) -> str | None:
        """The first condition of :data:`CONDITION_EDGES` that fails at theta2 = s, or None."""
        for condition in self.conditions:
            if not condition.holds(condition.values(s)):
                return condition.name
        return None

    def state(self, s: float) -> tuple[np.ndarray, np.ndarray] | None:
        """(q, v) with xi = 0, lam_z = 0, zdot_com > 0 and a touchdown at theta2 = s, or None."""
        if self.reason(s) is not None:
            return None
        sample = self.sample(s)
        return sample.q, sample.v


class ConditionSolver:
    """The momentum condition L = L_d of (13) on the lam_z = 0 states of one branch.

    ``miss(s)`` is L - L_d at theta2 = s, nan where ``states.reason(s)`` is not None (or the
    flight path for L_d cannot be planned); ``search()`` finds all its roots by
    :func:`pinhop.paper.roots.find_roots`.

    Args:
        states: the lam_z = 0 states (shared by both momentum rules).
        momentum_rule: "exact" or "eq16".
    """

    def __init__(self, states: LiftoffStates, momentum_rule: str) -> None:
        if momentum_rule not in MOMENTUM_RULES:
            raise PlanningError(f"{momentum_rule=}, expected one of {MOMENTUM_RULES}")
        self.states, self.momentum_rule = states, momentum_rule
        self.zd, self.target, self.planner = states.zd, states.target, states.planner

    def miss(self, s: float) -> float:
        """L - L_d at the lift-off state of s (nan where there is none) [kg m^2/s]."""
        state = self.states.state(s)
        if state is None:
            return math.nan
        q, v = state
        try:
            desired = self.desired_momentum(q, v, self.states.sample(s).t_f)
        except PlanningError:
            return math.nan
        return self.zd.robot.angular_momentum(q, v) - desired

    def desired_momentum(self, q: np.ndarray, v: np.ndarray, t_f: float | None = None) -> float:
        """L_d at a lift-off state: exact for the nominal flight path, or the paper's (16).

        Args:
            q: lift-off configuration (4,).
            v: lift-off velocity (4,).
            t_f: its landing time in theta_td [s], if known (computed if omitted).
        """
        robot, theta_td = self.zd.robot, self.target.theta_td
        if self.momentum_rule == "exact":
            return exact_momentum(robot, q, v, theta_td, self.planner)
        if t_f is None:
            t_f = landing_time(robot, q, v, theta_td, 0.0, self.planner.maps)
        return momentum_eq16(robot, q, t_f, theta_td, self.planner.maps)

    def search(self) -> RootSearch:
        """All roots of ``miss`` on theta2 in [-pi, pi], bracketed inside its domain."""
        return find_roots(
            self.miss,
            self.states.conditions,
            -math.pi,
            math.pi,
            SCAN_STEP,
            ROOT_TOLERANCE,
        )

    def solution(self, s: float) -> LiftoffState:
        """The :class:`LiftoffState` at a root s of ``miss``."""
        zd, robot = self.zd, self.zd.robot
        state = self.states.state(s)
        if state is None:
            raise PlanningError(
                f"theta2={s:.6f} rad has no lift-off state ({self.states.reason(s)})"
            )
        q, v = state
        t_f = landing_time(robot, q, v, self.target.theta_td, 0.0, self.planner.maps)
        tau, _, decoupling = zd.zeroing(q, v)
        return LiftoffState(
            d=zd.d,
            branch=zd.branch,
            q=q,
            v=v,
            t_f=t_f,
            momentum=robot.angular_momentum(q, v),
            desired_momentum=self.desired_momentum(q, v),
            momentum_eq16=momentum_eq16(robot, q, t_f, self.target.theta_td, self.planner.maps),
            torque=tau,
            decoupling=decoupling,
            normal_force_rate=self._normal_force_rate(s, v[3]),
            min_height=float(robot.points(q)[1:, 1].min()),
            com_velocity=robot.com_velocity(q, v),
        )

    def _normal_force_rate(self, s: float, s_dot: float) -> float:
        """d lam_z/dt = (A' + B' sdot^2) sdot + 2 B sdot sddot along (12) (A', B' by central
        differences in s: planning only)."""
        zd = self.zd
        eps = 1e-6
        plus, minus = zd.normal_force_coefficients(s + eps), zd.normal_force_coefficients(s - eps)
        rest_slope = (plus[0] - minus[0]) / (2 * eps)
        unit_slope = (plus[1] - minus[1]) / (2 * eps)
        _, unit = zd.normal_force_coefficients(s)
        s_ddot = -(zd.beta(s) * s_dot**2 + zd.gamma(s)) / zd.alpha(s)
        return (rest_slope + unit_slope * s_dot**2) * s_dot + 2.0 * unit * s_dot * s_ddot


def condition_roots(
    robot: Acrobot,
    target: LiftoffTarget,
    d: float,
    planner: FlightPlanner | None = None,
    momentum_rule: str = "exact",
    branches: tuple[int, ...] = (1, -1),
) -> list[LiftoffState]:
    """Every root x_lo of (13) for a fixed d, physical or not (see :attr:`LiftoffState.fault`).

    Args:
        robot: the acrobot.
        target: phi_d and theta_td.
        d: ground point offset [m].
        planner: flight planner whose nominal path defines the exact L_d.
        momentum_rule: "exact" (L_d for the planner's nominal theta2 path) or "eq16".
        branches: inverse-kinematics branches to search.
    """
    planner = default_flight_planner(robot, target.theta_td) if planner is None else planner
    found = []
    for branch in branches:
        states = LiftoffStates(ZeroDynamics(robot, d, target.phi_d, branch), target, planner)
        solver = ConditionSolver(states, momentum_rule)
        search = solver.search()
        for s in search.roots:
            [interval] = [i for i in search.intervals if i.low <= s <= i.high]
            below, above = s - interval.low, interval.high - s
            edge = interval.low_reason if below < above else interval.high_reason
            found.append(
                replace(solver.solution(s), edge=edge, edge_distance=float(min(below, above)))
            )
    return found


def solve_liftoff_conditions(
    robot: Acrobot,
    target: LiftoffTarget,
    d: float,
    planner: FlightPlanner | None = None,
    momentum_rule: str = "exact",
    branches: tuple[int, ...] = (1, -1),
) -> list[LiftoffState]:
    """All physical solutions x_lo of (13) for a fixed d (the roots without a fault).

    Physical: zdot_com > 0, a touchdown in theta_td exists, elbow and tip above the ground and
    lam_z decreasing through 0 (so lam_z > 0 just before). The torque limit and the singular
    margin are left to the caller (they rank candidates, :func:`plan_liftoff`).

    Args:
        robot: the acrobot.
        target: phi_d and theta_td.
        d: ground point offset [m].
        planner: flight planner whose nominal path defines the exact L_d.
        momentum_rule: "exact" (L_d for the planner's nominal theta2 path) or "eq16".
        branches: inverse-kinematics branches to search.
    """
    roots = condition_roots(robot, target, d, planner, momentum_rule, branches)
    return [x for x in roots if not x.fault]
