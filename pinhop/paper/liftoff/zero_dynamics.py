"""The lift-off target and the zero dynamics (12) of the lift-off output on a branch of the
constraint curve, with their equilibria (section 3.2; :mod:`pinhop.paper.liftoff.plan` gives the
whole derivation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.integrate import quad
from scipy.optimize import brentq

from pinhop.errors import InfeasibleError, PlanningError
from pinhop.paper.flight.maps import PlanarMaps
from pinhop.paper.flight.planner import FlightPlanner
from pinhop.paper.outputs import ComElevationOutput, affine_dynamics_full
from pinhop.robot.model import Acrobot

__all__ = [
    "Equilibrium",
    "LiftoffTarget",
    "ZeroDynamics",
    "check_touchdown_posture",
    "default_flight_planner",
    "momentum_eq16",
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
        """The coordinates chi = (h_lo, L_f h_lo, theta2, p1) of (9).

        Public API of the reproduction record (the paper's coordinates, held by the tests);
        the controllers do not need it."""
        grad = self.output.jacobian(q, 0.0)
        return np.array([self.output.value(q, 0.0), grad @ v, q[3], self.momentum(q, v)])

    def canonical_form(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(b, a, zeta) of (10) in stance: xi2' = b + a tau, eta' = zeta (no tau in zeta).

        Public API of the reproduction record (the paper's normal form, held by the tests);
        the controllers do not need it."""
        dyn = affine_dynamics_full(self.robot, q, v, "stance")
        grad = self.output.jacobian(q, 0.0)
        b = float(grad @ dyn.a0 + self.output.drift(q, v, 0.0))
        return b, float(grad @ dyn.b), np.array([v[3], -self.gamma_at(q)])

    def zeroing(self, q: np.ndarray, v: np.ndarray) -> tuple[float, np.ndarray, float]:
        """(c_lo [N m], lam under c_lo [N], L_g L_f h_lo) at a stance state (eq. (11)).

        By the lift-off controller's one-pass kernel
        (:func:`pinhop.paper.liftoff.stance.stance_terms`, tested against the KKT solve).
        """
        # imported here: pinhop.paper.liftoff imports this module
        from pinhop.paper.liftoff.stance import stance_terms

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
        """E = p1^2 / 2 + W(theta2), conserved on xi = 0 under c_lo [J].

        Public API of the reproduction record (Shiriaev's integral of the zero dynamics, held
        by the tests); the controllers do not need it."""
        return 0.5 * self.momentum(q, v) ** 2 + self.potential(float(q[3]), s_ref)

    def equilibria(self) -> list[Equilibrium]:
        """The equilibria of (12) on this branch, with their type.

        Public API of the reproduction record (saddles and centres of the zero dynamics, held
        by the tests); the planner does not need it."""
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
