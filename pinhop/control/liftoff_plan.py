"""Lift-off planning of the stance phase (paper section 3.2): zero dynamics, (13), t_f, d_C, U_dC.

The output is h_lo(theta, d) = phi(theta, d) - phi_d of eq. (8)
(:class:`pinhop.outputs.ComElevationOutput`): phi is the elevation of the CoM seen from the
ground point P = O + (d, 0), at signed horizontal distance d from the foot O (d > 0 on the +x
side, the side the robot moves to for phi_d < 90 deg). With h_lo = 0 the CoM lies on the line
l through P at elevation phi_d, at the distance sigma from P along l fixed by the foot-to-CoM
distance R(theta2):

    sigma^2 + 2 sigma d cos(phi_d) + d^2 = R(theta2)^2,

two roots, the two inverse-kinematics branches (``branch`` = +1 / -1, sign of the square root);
on a branch theta1 = Theta1(theta2), so s = theta2 parametrises the constraint curve (the paper's
w = (theta2, theta2dot) of (12)).

Coordinates (9): chi = (xi, eta) = (h_lo, L_f h_lo, theta2, p1) with p1 = M11 theta1dot +
M12 theta2dot the momentum conjugate to theta1, the angular momentum about the foot. The stance
Lagrangian does not depend on theta1 except through gravity and the theta1 row is unactuated, so
the canonical form (10) has eta' = zeta = (theta2dot, -G1(theta)), with G1 = m g x_com (the
CoM's horizontal offset from the foot): the torque does not enter eta at all.

Zero dynamics (12). On xi = 0, p1 = alpha(s) sdot with alpha = M11 Theta1' + M12, so

    alpha(s) sddot + beta(s) sdot^2 + gamma(s) = 0,   beta = alpha', gamma = G1(Theta(s)),

and E = p1^2 / 2 + W(s), W' = alpha gamma, is conserved (Shiriaev's integral of a virtual
holonomic constraint). Equilibria sit where the CoM is above the foot (gamma = 0) and are saddles
where gamma'/alpha < 0 (a maximum of W: the "non-minimum phase" of the paper) and centres where
gamma'/alpha > 0. alpha = 0 is exactly where L_g L_f h_lo = 0 (relative degree lost).

Lift-off conditions (13): on xi = 0 and under c_lo the normal force is quadratic in sdot, lam_z
= A(s) + B(s) sdot^2, so lam_z = 0 fixes |sdot| for each s, the sign is the one that moves the
CoM up the line, and L = L_d becomes one equation f(s) = L - L_d = 0. f is defined only on part
of the circle (:class:`LiftoffStates`: a CoM point on l, a lam_z = 0 state, a touchdown in
theta_td), and the physical roots sit right next to an edge of that domain (a plain grid in s
loses them where the neighbouring sample is undefined): the edges are bisected on the condition
that fails there, f is bracketed inside each defined interval, refined by brentq, and a sign
change is a root only where |f| <= 1e-10 (not across a pole or a jump; :mod:`pinhop.roots`,
:class:`ConditionSolver`). t_f is the ballistic CoM time to the height of the touchdown posture
with the foot on the ground (:func:`pinhop.control.flight_plan.landing_time`); where its square
root has a negative argument (the apex is too low for that posture) there is no touchdown in
theta_td: the paper then keeps "only the first term" (the apex time), which lands in another
posture; we reject that d instead. L_d is the exact one for the flight planner's nominal theta2
path (:func:`pinhop.control.flight_plan.exact_momentum`: theta1(t_f) is affine in L); the
paper's (16) (K1 taken at theta_td for the whole flight) is also reported. (16) is exact for a
theta2 that jumps to theta2_td at lift-off and is held.

U_dC (14) is integrated backward in time from x_lo on the zero dynamics, in (s, p1), until a
link reaches the ground, lam_z reaches 0, the robot comes to rest, |L_g L_f h| falls below the
singular margin or |c_lo| reaches the torque limit (:class:`LiftoffArc`).

Measured on the default robot (1 kg, 1 m uniform links) for phi_d = 60 deg, theta_td = (120,
+30) deg, on a 1 cm scan of d in [-0.6, 0.6] m: (13) has one physical solution per d (branch +1,
theta2 from -116.2 to -107.6 deg, theta2dot near 13 rad/s) for d in [-0.27, +0.03] m with the
exact L_d and [-0.27, +0.06] m with (16); below, the root crosses the singular set L_g L_f h = 0
and lam_z rises through 0 there; above, it leaves the domain where the foot would meet the ground
rising at t_f. t_f grows towards the singular set, so d_C sits on the singular margin (-0.237 m,
t_f = 0.567 s, L_d = 1.721 kg m^2/s); U_dC is a 0.1 s swing that starts with the tip near the
ground, and needs |c_lo| of 28..90 N m along it, above a 20 N m elbow (:func:`plan_liftoff` then
raises InfeasibleError); the default URDF's limit is 80 N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.integrate import quad, solve_ivp
from scipy.optimize import brentq, minimize_scalar

from pinhop.control.flight_plan import (
    FlightPlanner,
    NoTouchdownError,
    PlanarMaps,
    exact_momentum,
    landing_time,
)
from pinhop.errors import InfeasibleError, PlanningError
from pinhop.ivp_events import TerminalEvent
from pinhop.model import Acrobot
from pinhop.outputs import ComElevationOutput, affine_dynamics_full
from pinhop.roots import Condition, RootSearch, find_roots

__all__ = [
    "ARC_STOPS",
    "CONDITION_EDGES",
    "EDGES",
    "FAULTS",
    "ConditionSolver",
    "Equilibrium",
    "LiftoffArc",
    "LiftoffPlan",
    "LiftoffState",
    "LiftoffStates",
    "LiftoffTarget",
    "OffsetRange",
    "PlanSettings",
    "SweepPoint",
    "ZeroDynamics",
    "check_touchdown_posture",
    "condition_roots",
    "default_flight_planner",
    "evaluate_offset",
    "momentum_eq16",
    "physical_ranges",
    "plan_liftoff",
    "solve_liftoff_conditions",
]

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(48)
_S_GRID = np.linspace(-math.pi + 1e-3, math.pi - 1e-3, 241)
MOMENTUM_RULES = ("exact", "eq16")


NOMINAL_FOLD = 0.3  # [rad] fold amplitude of the flight path L_d is computed for


def default_flight_planner(robot: Acrobot, theta_td: tuple[float, float]) -> FlightPlanner:
    """The flight planner whose nominal theta2 path defines the exact L_d by default.

    Its fold amplitude is pinned to ``NOMINAL_FOLD`` so that the lift-off plan does not change
    with the flight planner's defaults; pass another planner to plan for another path.
    """
    return FlightPlanner(robot, theta_td, nominal_fold=NOMINAL_FOLD)


@dataclass(frozen=True)
class LiftoffTarget:
    """Purposes A and B of the stance phase.

    Attributes:
        phi_d: desired direction of the CoM velocity at lift-off, in (0, pi) [rad].
        theta_td: desired touchdown posture (theta1_td, theta2_td) [rad], our convention.
    """

    phi_d: float
    theta_td: tuple[float, float]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.phi_d) and 0.0 < self.phi_d < math.pi):
            raise InfeasibleError(
                f"phi_d={math.degrees(self.phi_d):.3f} deg, expected 0 < phi_d < 180 deg "
                "(the CoM must leave the ground upward)"
            )
        if len(self.theta_td) != 2 or not all(math.isfinite(x) for x in self.theta_td):
            raise InfeasibleError(f"theta_td={self.theta_td}, expected two finite angles [rad]")


def check_touchdown_posture(robot: Acrobot, theta_td: tuple[float, float]) -> None:
    """Raise InfeasibleError unless the foot is the lowest point of the posture theta_td."""
    q = np.array([0.0, 0.0, theta_td[0], theta_td[1]])
    heights = robot.points(q)[1:, 1]
    if np.any(heights <= 0.0):
        raise InfeasibleError(
            f"theta_td={np.degrees(theta_td)} deg puts the elbow/tip at heights {heights} m "
            "relative to the foot, expected the foot to be the lowest point (> 0)"
        )


def momentum_eq16(
    robot: Acrobot,
    q_lo: np.ndarray,
    t_f: float,
    theta_td: tuple[float, float],
    maps: PlanarMaps | None = None,
) -> float:
    """L_d of the paper's (16): K1(theta_td)/t_f ((theta1_td - theta1_lo) - (J_td - J_lo)).

    J is the integral of -(K2/K1) dtheta2, which depends on the end points of theta2 only:
    J_td - J_lo = -int_{theta2_lo}^{theta2_td} K2/K1 dtheta2, by 48-point Gauss-Legendre.

    Args:
        robot: the acrobot.
        q_lo: lift-off configuration (4,).
        t_f: flight time [s].
        theta_td: touchdown posture [rad].
        maps: the robot's PlanarMaps (built if omitted).
    """
    maps = PlanarMaps(robot) if maps is None else maps
    low, high = float(q_lo[3]), float(theta_td[1])
    half = 0.5 * (high - low)
    k1, k2 = maps.K(low + half * (1.0 + _GAUSS_NODES))
    jump = -half * float(_GAUSS_WEIGHTS @ (k2 / k1))
    k1_td, _ = maps.K(high)
    return float(k1_td) / t_f * ((theta_td[0] - float(q_lo[2])) - jump)


@dataclass(frozen=True)
class Equilibrium:
    """An equilibrium of the zero dynamics (CoM above the foot, at rest).

    Attributes:
        s: theta2 [rad].
        q: configuration (4,).
        kind: "saddle" or "centre".
        rate: eigenvalue magnitude sqrt(|gamma'/alpha|) [1/s].
    """

    s: float
    q: np.ndarray
    kind: str
    rate: float


class ZeroDynamics:
    """The zero dynamics (12) of h_lo on one inverse-kinematics branch, foot at the origin.

    Args:
        robot: the acrobot.
        d: ground point offset of h_lo [m].
        phi_d: line elevation [rad].
        branch: +1 or -1, the root of the line-circle intersection.
    """

    def __init__(self, robot: Acrobot, d: float, phi_d: float, branch: int = 1) -> None:
        if branch not in (1, -1):
            raise PlanningError(f"{branch=}, expected +1 or -1")
        self.robot = robot
        self.output = ComElevationOutput(robot, d, phi_d)
        self.d, self.phi_d, self.branch = float(d), float(phi_d), branch
        self.maps = PlanarMaps(robot)
        self.weight = robot.total_mass * -float(robot.model.gravity.linear[2])
        self._u = np.array([math.cos(phi_d), math.sin(phi_d)])
        self._data = robot.model.createData()

    # ------------------------------------------------------------------ constraint curve
    def line_discriminant(self, s: float) -> float:
        """R(s)^2 - (d sin phi_d)^2: >= 0 where the line l has a point at distance R(s) from the
        foot [m^2]."""
        offset = self.maps.com_offset(0.0, s)
        return float(offset @ offset) - (self.d * self._u[1]) ** 2

    def line_coordinate(self, s: float) -> float:
        """sigma(s): distance of the CoM from P along l [m]; nan off this branch's domain."""
        disc = self.line_discriminant(s)
        if disc < 0.0:
            return math.nan
        sigma = self.line_root(disc)
        return sigma if sigma > 0.0 else math.nan

    def line_root(self, disc: float) -> float:
        """The branch's root sigma of the line-circle equation, from its discriminant [m]."""
        return -self.d * self._u[0] + self.branch * math.sqrt(disc)

    def configuration(self, s: float) -> np.ndarray:
        """q on the constraint curve (foot at the origin) [m, rad]."""
        sigma = self.line_coordinate(s)
        if math.isnan(sigma):
            raise PlanningError(
                f"theta2={s:.6f} rad is off branch {self.branch} of h_lo = 0 for d={self.d}, "
                f"phi_d={math.degrees(self.phi_d):.3f} deg (no CoM position on the line above "
                "the ground at that foot-to-CoM distance)"
            )
        com = np.array([self.d, 0.0]) + sigma * self._u
        offset = self.maps.com_offset(0.0, s)
        theta1 = math.atan2(com[1], com[0]) - math.atan2(offset[1], offset[0])
        return np.array([0.0, 0.0, theta1, s])

    def tangent(self, q: np.ndarray) -> np.ndarray:
        """dq/ds on the curve: (0, 0, Theta1', 1) with Theta1' = -h_theta2 / h_theta1."""
        grad = self.output.jacobian(q, 0.0)
        return np.array([0.0, 0.0, -grad[3] / grad[2], 1.0])

    def state(self, s: float, s_dot: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) on xi = 0 at theta2 = s, theta2dot = s_dot."""
        q = self.configuration(s)
        return q, self.tangent(q) * s_dot

    # ------------------------------------------------------------------ canonical form (9)-(10)
    def momentum(self, q: np.ndarray, v: np.ndarray) -> float:
        """p1 = M11 theta1dot + M12 theta2dot, eta_2 of (9) [kg m^2/s]."""
        return float(self.robot.mass_matrix(q)[2] @ v)

    def chi(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The coordinates chi = (h_lo, L_f h_lo, theta2, p1) of (9)."""
        grad = self.output.jacobian(q, 0.0)
        return np.array([self.output.value(q, 0.0), grad @ v, q[3], self.momentum(q, v)])

    def canonical_form(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(b, a, zeta) of (10) in stance: xi2' = b + a tau, eta' = zeta (no tau in zeta)."""
        dyn = affine_dynamics_full(self.robot, q, v, "stance")
        grad = self.output.jacobian(q, 0.0)
        b = float(grad @ dyn.a0 + self.output.drift(q, v, 0.0))
        return b, float(grad @ dyn.b), np.array([v[3], -self.gamma_at(q)])

    def zeroing(self, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray, float]:
        """(c_lo [N m], lam under c_lo [N], L_g L_f h_lo) at a stance state (eq. (11)).

        By the lift-off controller's one-pass kernel
        (:func:`pinhop.control.liftoff.stance_terms`, tested against the KKT solve).
        """
        # imported here: pinhop.control.liftoff imports this module
        from pinhop.control.liftoff import stance_terms

        terms = stance_terms(self.robot, self._data, q, v, self.d, self.phi_d)
        tau = terms.zeroing
        lam = np.array([terms.lam0[0] + terms.lam_b[0] * tau, terms.lam0[1] + terms.lam_b[1] * tau])
        return tau, lam, terms.decoupling

    # ------------------------------------------------------------------ zero dynamics (12)
    def alpha(self, s: float) -> float:
        """alpha(s) = M11 Theta1' + M12 [kg m^2]."""
        q = self.configuration(s)
        return float(self.robot.mass_matrix(q)[2] @ self.tangent(q))

    def beta(self, s: float) -> float:
        """beta(s) = alpha'(s) = e1^T (M Theta'' + C(Theta, Theta') Theta') [kg m^2]."""
        q = self.configuration(s)
        tangent = self.tangent(q)
        grad = self.output.jacobian(q, 0.0)
        curvature = np.zeros(4)
        curvature[2] = -self.output.drift(q, tangent, 0.0) / grad[2]
        model, data = self.robot.model, self.robot.data
        coriolis = pin.nonLinearEffects(model, data, q, tangent)[2] - self.gamma_at(q)
        return float(self.robot.mass_matrix(q)[2] @ curvature + coriolis)

    def gamma_at(self, q: np.ndarray) -> float:
        """G1(theta) = m g x_com (relative to the foot) [N m]."""
        return self.weight * float(self.robot.com(q)[0] - q[0])

    def gamma(self, s: float) -> float:
        """gamma(s) = G1(Theta(s)) [N m]."""
        return self.gamma_at(self.configuration(s))

    def rhs(self, t: float, w: np.ndarray) -> np.ndarray:
        """d/dt (s, p1) = (p1 / alpha(s), -gamma(s))."""
        q = self.configuration(float(w[0]))
        alpha = float(self.robot.mass_matrix(q)[2] @ self.tangent(q))
        return np.array([w[1] / alpha, -self.gamma_at(q)])

    def potential(self, s: float, s_ref: float) -> float:
        """W(s) = int_{s_ref}^{s} alpha gamma ds [J] (adaptive quadrature)."""
        value, _ = quad(lambda x: self.alpha(x) * self.gamma(x), s_ref, s, epsabs=1e-13)
        return value

    def invariant(self, q: np.ndarray, v: np.ndarray, s_ref: float) -> float:
        """E = p1^2 / 2 + W(theta2), conserved on xi = 0 under c_lo [J]."""
        return 0.5 * self.momentum(q, v) ** 2 + self.potential(float(q[3]), s_ref)

    def equilibria(self) -> list[Equilibrium]:
        """The equilibria of (12) on this branch, with their type."""
        values = []
        for s in _S_GRID:
            try:
                values.append(self.gamma(s))
            except PlanningError:
                values.append(math.nan)
        found = []
        for k in range(len(_S_GRID) - 1):
            g0, g1 = values[k], values[k + 1]
            if not (math.isfinite(g0) and math.isfinite(g1)) or g0 * g1 > 0.0:
                continue
            s = brentq(self.gamma, _S_GRID[k], _S_GRID[k + 1], xtol=1e-13)
            q = self.configuration(s)
            slope = self.weight * float(self.robot.com_jacobian(q)[0] @ self.tangent(q))
            ratio = slope / self.alpha(s)
            kind = "saddle" if ratio < 0.0 else "centre"
            found.append(Equilibrium(s=s, q=q, kind=kind, rate=math.sqrt(abs(ratio))))
        return found

    def normal_force_coefficients(self, s: float) -> tuple[float, float]:
        """(A, B) with lam_z = A + B sdot^2 on xi = 0 under c_lo [N, N s^2]."""
        q = self.configuration(s)
        return self.normal_force_at(q, self.tangent(q))[:2]

    def normal_force_at(self, q: np.ndarray, tangent: np.ndarray) -> tuple[float, float, float]:
        """(A, B) of :meth:`normal_force_coefficients` and L_g L_f h_lo at q on the curve, with
        the tangent dq/ds."""
        _, lam_rest, decoupling = self.zeroing(q, np.zeros(4))
        lam_unit = self.zeroing(q, tangent)[1][1]
        return lam_rest[1], lam_unit - lam_rest[1], decoupling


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
    :class:`pinhop.roots.Condition` (``conditions``), each decided by the signs of continuous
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
    :func:`pinhop.roots.find_roots`.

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


ARC_STOPS = ("ground", "normal_force", "rest", "singular", "torque", "duration")


class LiftoffArc:
    """U_dC of (14): the zero-dynamics arc that reaches x_lo with lam_z > 0, as a curve.

    Integrated backward in time from x_lo in w = (theta2, p1) (DOP853 with dense output). The
    arc parameter u is the time left until lift-off [s]: u = 0 is x_lo, u = ``duration`` the
    earliest point, where the backward integration stopped (``stop``: a link reached the
    ground, lam_z reached 0, the robot came to rest, |L_g L_f h| reached the singular margin,
    |c_lo| reached the torque limit, or the duration cap).

    Args:
        zd: zero dynamics of the plan's d and branch.
        liftoff: the lift-off state x_lo.
        torque_limit: |c_lo| bound on the arc [N m].
        min_decoupling: singular margin on |L_g L_f h_lo|.
        clearance: the arc stops where elbow or tip come this close to the ground [m].
        max_duration: cap on the arc duration [s].
    """

    def __init__(
        self,
        zd: ZeroDynamics,
        liftoff: LiftoffState,
        torque_limit: float,
        min_decoupling: float = 0.0,
        clearance: float = 0.0,
        max_duration: float = 3.0,
    ) -> None:
        self.zd = zd
        self.liftoff = liftoff
        w0 = np.array([liftoff.q[3], zd.momentum(liftoff.q, liftoff.v)])
        limits = {
            "ground": lambda w: (
                float(zd.robot.points(zd.configuration(w[0]))[1:, 1].min()) - clearance
            ),
            "normal_force": lambda w: self._zeroing(w)[1][1] - 1e-9 * zd.weight,
            "rest": lambda w: w[1] * w0[1],
            "singular": lambda w: abs(self._zeroing(w)[2]) - min_decoupling,
            "torque": lambda w: torque_limit - abs(self._zeroing(w)[0]),
        }
        events = []
        for limit in limits.values():

            def event(u: float, w: np.ndarray, limit=limit) -> float:
                return limit(w)

            events.append(TerminalEvent(event, -1.0))
        self._cache: tuple[bytes, tuple[float, np.ndarray, float]] | None = None
        sol = solve_ivp(
            lambda u, w: -zd.rhs(u, w),
            (0.0, max_duration),
            w0,
            method="DOP853",
            rtol=1e-11,
            atol=1e-11,
            max_step=0.005,
            events=events,
            dense_output=True,
        )
        if sol.status == -1:
            raise PlanningError(f"backward integration of the zero dynamics failed: {sol.message}")
        self.stop = "duration"
        self.duration = float(sol.t[-1])
        for kind, times in zip(limits, sol.t_events, strict=True):
            if times.size and times[0] <= self.duration:
                self.stop, self.duration = kind, float(times[0])
        self._solution = sol.sol

    def _zeroing(self, w: np.ndarray) -> tuple[float, np.ndarray, float]:
        key = w.tobytes()
        if self._cache is None or self._cache[0] != key:
            q, v = self._state(w)
            self._cache = (key, self.zd.zeroing(q, v))
        return self._cache[1]

    def _state(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self.zd.configuration(float(w[0]))
        tangent = self.zd.tangent(q)
        alpha = float(self.zd.robot.mass_matrix(q)[2] @ tangent)
        return q, tangent * (w[1] / alpha)

    @property
    def range(self) -> tuple[float, float]:
        """(0, duration): the arc parameter u, time left until lift-off [s]."""
        return (0.0, self.duration)

    def state(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) on the arc u seconds before lift-off (foot at the origin)."""
        if not 0.0 <= u <= self.duration:
            raise PlanningError(f"arc parameter u={u}, expected 0 <= u <= {self.duration}")
        return self._state(self._solution(u))

    @property
    def start(self) -> tuple[np.ndarray, np.ndarray]:
        """The earliest point of the arc."""
        return self.state(self.duration)

    def profile(self, samples: int = 200) -> dict[str, np.ndarray]:
        """u, c_lo, lam (x, z) and L_g L_f h sampled on the arc."""
        u = np.linspace(0.0, self.duration, samples)
        rows = [self.zd.zeroing(*self.state(x)) for x in u]
        return {
            "u": u,
            "torque": np.array([r[0] for r in rows]),
            "lam": np.array([r[1] for r in rows]),
            "decoupling": np.array([r[2] for r in rows]),
        }


@dataclass(frozen=True)
class SweepPoint:
    """t_f(d) of Fig. 3 with what limits it.

    Attributes:
        d: ground point offset [m].
        liftoff: the longest-flight physical x_lo of (13), or None.
        arc: its U_d arc (torque and singular set not stopping it), or None.
        peak_torque: largest |c_lo| on the arc [N m].
        min_decoupling: smallest |L_g L_f h_lo| on the arc.
        limit: "" if feasible, else "no solution" (no root of (13)), the fault of the roots
            when none is physical ("ground", "lam_z_rising"), or on the arc of a physical one
            "singular" (|L_g L_f h_lo| under the margin) or "torque" (|c_lo| over its share of
            the limit).
        roots: every root of (13) at d, physical or not.
    """

    d: float
    liftoff: LiftoffState | None
    arc: LiftoffArc | None
    peak_torque: float
    min_decoupling: float
    limit: str
    roots: tuple[LiftoffState, ...] = ()

    @property
    def feasible(self) -> bool:
        return not self.limit

    @property
    def t_f(self) -> float:
        return self.liftoff.t_f if self.liftoff is not None else math.nan


@dataclass(frozen=True)
class OffsetRange:
    """A range of d on a sweep where (13) has a physical solution, with what stops each end.

    Attributes:
        low: the lowest d of the range on the sweep [m].
        high: the highest d [m].
        low_stop: what stops it below ``low`` (see :func:`physical_ranges`).
        high_stop: what stops it above ``high``.
    """

    low: float
    high: float
    low_stop: str
    high_stop: str


FAULTS = {
    "ground": "elbow or tip at or under the ground",
    "lam_z_rising": "lam_z rising through 0",
}
"""What rules out a root of (13) (:attr:`LiftoffState.fault`), in words."""

EDGES = {
    "line": "no CoM point on the line l",
    "lam_z": "no lam_z = 0 state",
    "touchdown": "no touchdown in theta_td (apex too low, or the foot meets the ground rising)",
    "": "the end of the theta2 range",
}
"""The edges of the domain of (13) (:data:`CONDITION_EDGES`), in words."""


def _stop(inside: LiftoffState, outside: SweepPoint | None) -> str:
    """What ends the physical solutions between a lift-off and the next sweep point."""
    if outside is None:
        return "the end of the sweep"
    if outside.roots:
        near = min(outside.roots, key=lambda x: abs(x.q[3] - inside.q[3]))
        crossed = near.decoupling * inside.decoupling < 0.0
        return FAULTS[near.fault] + (", past the singular set L_g L_f h = 0" if crossed else "")
    return f"no root: it leaves the domain of (13) where there is {EDGES[inside.edge]}"


def physical_ranges(sweep: list[SweepPoint]) -> list[OffsetRange]:
    """The ranges of consecutive d of a sweep where (13) has a physical solution.

    Each end's stop, in words: the fault of the nearest root at the next d (:data:`FAULTS`,
    noting a crossing of the singular set L_g L_f h_lo = 0), or, where (13) has no root there,
    the domain edge the last root was next to (:data:`EDGES`), or the end of the sweep.
    """
    points = sorted(sweep, key=lambda p: p.d)
    ranges = []
    k = 0
    while k < len(points):
        if points[k].liftoff is None:
            k += 1
            continue
        first = k
        while k + 1 < len(points) and points[k + 1].liftoff is not None:
            k += 1
        low, high = points[first], points[k]
        below = points[first - 1] if first > 0 else None
        above = points[k + 1] if k + 1 < len(points) else None
        if low.liftoff is not None and high.liftoff is not None:
            ranges.append(
                OffsetRange(low.d, high.d, _stop(low.liftoff, below), _stop(high.liftoff, above))
            )
        k += 1
    return ranges


@dataclass(frozen=True)
class PlanSettings:
    """Settings of :func:`plan_liftoff`.

    Attributes:
        momentum_rule: "exact" (L_d for the flight planner's nominal path) or "eq16".
        torque_margin: share of the torque limit c_lo may use on the planned arc [-].
        min_decoupling: singular margin on |L_g L_f h_lo| along the arc.
        clearance: the arc starts where elbow or tip come this close to the ground [m].
    """

    momentum_rule: str = "exact"
    torque_margin: float = 0.75
    min_decoupling: float = 0.05
    clearance: float = 0.05


def evaluate_offset(
    robot: Acrobot,
    target: LiftoffTarget,
    d: float,
    planner: FlightPlanner,
    settings: PlanSettings,
) -> SweepPoint:
    """Solve (13) at one d and rank it against the torque limit and the singular margin."""
    roots = tuple(condition_roots(robot, target, d, planner, settings.momentum_rule))
    solutions = [x for x in roots if not x.fault]
    if not solutions:
        limit = max(roots, key=lambda x: x.t_f).fault if roots else "no solution"
        return SweepPoint(d, None, None, math.nan, math.nan, limit, roots)
    liftoff = max(solutions, key=lambda x: x.t_f)
    zd = ZeroDynamics(robot, d, target.phi_d, liftoff.branch)
    arc = LiftoffArc(zd, liftoff, math.inf, 0.0, settings.clearance)
    profile = arc.profile()
    peak = float(np.abs(profile["torque"]).max())
    least = float(np.abs(profile["decoupling"]).min())
    limit = ""
    if least < settings.min_decoupling:
        limit = "singular"
    elif peak > settings.torque_margin * robot.torque_limit:
        limit = "torque"
    return SweepPoint(d, liftoff, arc, peak, least, limit, roots)


@dataclass(frozen=True)
class LiftoffPlan:
    """The stance plan: d_C, x_lo, t_f, L_d and the arc U_dC.

    Attributes:
        target: phi_d and theta_td.
        d: the chosen offset d_C [m].
        liftoff: x_lo at d_C.
        arc: U_dC, stopped by the ground, lam_z, rest, the singular margin or the torque limit.
        zero_dynamics: the zero dynamics at d_C.
        sweep: t_f(d) (Fig. 3).
        limit: what bounds d_C: "interior" (a maximum of t_f) or the limit met next to it.
        settings: the planning settings.
    """

    target: LiftoffTarget
    d: float
    liftoff: LiftoffState
    arc: LiftoffArc
    zero_dynamics: ZeroDynamics
    sweep: list[SweepPoint]
    limit: str
    settings: PlanSettings = field(default_factory=PlanSettings)

    @property
    def t_f(self) -> float:
        """Planned flight time [s]."""
        return self.liftoff.t_f

    @property
    def desired_momentum(self) -> float:
        """L_d [kg m^2/s]."""
        return self.liftoff.desired_momentum


def plan_liftoff(
    robot: Acrobot,
    phi_d: float,
    theta_td: tuple[float, float],
    ds: np.ndarray | None = None,
    settings: PlanSettings | None = None,
    planner: FlightPlanner | None = None,
) -> LiftoffPlan:
    """Plan the lift-off: t_f(d) over ``ds``, d_C maximising t_f, x_lo and U_dC.

    The coarse maximum over ``ds`` is refined: between its neighbours by a bounded scalar search
    if it is interior, else by bisection towards the limit it sits on.

    Args:
        robot: the acrobot.
        phi_d: lift-off direction, in (0, pi) [rad].
        theta_td: touchdown posture (theta1_td, theta2_td) [rad], our convention.
        ds: coarse offsets [m] (default -0.6 .. 0.6 m in 5 cm steps).
        settings: planning settings.
        planner: flight planner whose nominal path defines the exact L_d.

    Raises:
        InfeasibleError: bad phi_d or theta_td, or no d gives a feasible lift-off.
    """
    target = LiftoffTarget(float(phi_d), (float(theta_td[0]), float(theta_td[1])))
    check_touchdown_posture(robot, target.theta_td)
    settings = PlanSettings() if settings is None else settings
    planner = default_flight_planner(robot, target.theta_td) if planner is None else planner
    ds = np.linspace(-0.6, 0.6, 25) if ds is None else np.asarray(ds, dtype=float)
    sweep = [evaluate_offset(robot, target, float(d), planner, settings) for d in ds]
    feasible = [k for k, p in enumerate(sweep) if p.feasible]
    if not feasible:
        found = [p for p in sweep if p.liftoff is not None]
        detail = (
            "; solutions of (13) exist for d in "
            f"[{found[0].d:.3f}, {found[-1].d:.3f}] m but need |c_lo| up to "
            f"{min(p.peak_torque for p in found):.1f} N m or more on U_d (limit "
            f"{settings.torque_margin:.2f} x {robot.torque_limit:.1f} N m) or come within the "
            f"singular margin {settings.min_decoupling}"
            if found
            else ""
        )
        raise InfeasibleError(
            f"no d in [{ds[0]:.3f}, {ds[-1]:.3f}] m gives a feasible lift-off for "
            f"phi_d={math.degrees(phi_d):.2f} deg, theta_td={np.degrees(theta_td)} deg{detail}"
        )
    best = max(feasible, key=lambda k: sweep[k].t_f)
    chosen, limit = _refine(robot, target, planner, settings, sweep, best)
    assert chosen.arc is not None and chosen.liftoff is not None, "a feasible point has both"
    zd = chosen.arc.zd
    arc = LiftoffArc(
        zd, chosen.liftoff, robot.torque_limit, settings.min_decoupling, settings.clearance
    )
    return LiftoffPlan(target, chosen.d, chosen.liftoff, arc, zd, sweep, limit, settings)


def _refine(
    robot: Acrobot,
    target: LiftoffTarget,
    planner: FlightPlanner,
    settings: PlanSettings,
    sweep: list[SweepPoint],
    best: int,
) -> tuple[SweepPoint, str]:
    """Refine the coarse maximum of t_f: an interior maximum, or the limit next to it."""

    def at(d: float) -> SweepPoint:
        return evaluate_offset(robot, target, d, planner, settings)

    neighbours = [k for k in (best - 1, best + 1) if 0 <= k < len(sweep)]
    if len(neighbours) == 2 and all(sweep[k].feasible for k in neighbours):
        result = minimize_scalar(
            lambda d: -at(d).t_f,
            bounds=(sweep[neighbours[0]].d, sweep[neighbours[1]].d),
            method="bounded",
            options={"xatol": 1e-4},
        )
        point = at(float(result.x))
        return (point, "interior") if point.feasible else (sweep[best], "interior")
    candidates = [(sweep[best], "edge of the searched range")]
    for k in neighbours:
        if sweep[k].feasible:
            continue
        inside, outside = sweep[best], sweep[k]
        for _ in range(8):  # bisection towards the limit, to 1/256 of the grid step
            middle = at(0.5 * (inside.d + outside.d))
            inside, outside = (middle, outside) if middle.feasible else (inside, middle)
        candidates.append((inside, outside.limit))
    return max(candidates, key=lambda c: c[0].t_f)
