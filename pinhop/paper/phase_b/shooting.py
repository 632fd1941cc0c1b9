"""Phase B's reference s(t), its reduced stance dynamics and the backward single shooting (section
5.2.1; :mod:`pinhop.paper.phase_b.plan` gives the problem and what we changed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import pinocchio as pin
from numpy.polynomial import polynomial as npoly
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from pinhop.errors import SingularityError
from pinhop.paper.polynomial import horner
from pinhop.robot.model import Acrobot

__all__ = [
    "PAPER_REFERENCE",
    "PHASE_B_LAMBDA_MIN_FRACTION",
    "ReducedStance",
    "TakeoffArc",
    "TakeoffPoint",
    "paper_reference_rate",
    "reference_coefficients",
]

PHASE_B_LAMBDA_MIN_FRACTION = 0.05
"""Default lam_min of phase B as a fraction of the robot's weight m g."""

PAPER_REFERENCE = (1.1, 1.9, 0.6, 0.0, -1.1, 0.6)
"""The paper's printed s(t) (section 5.3), coefficients lowest degree first [rad, t in s]."""
PAPER_T_B = 1.4
COEFFICIENT_BOUND = 100.0
"""Bound on the free coefficients c4 .. cn of s in u = t / T_b [rad]."""


def paper_reference_rate(t: float = -PAPER_T_B) -> float:
    """sdot(t) of the paper's printed s(t) [rad/s]; at t = -T_b = -1.4 s it is 23.8, not 0."""
    return float(np.polynomial.Polynomial(PAPER_REFERENCE).deriv()(t))


class TakeoffArc(Protocol):
    """States x_pl from which the lift-off can start (U_dC of eq. (14)), as a curve."""

    @property
    def range(self) -> tuple[float, float]:
        """(low, high) of the arc parameter."""
        ...

    def state(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at arc parameter u, foot at the origin, in stance."""
        ...


class TakeoffPoint:
    """A single take-off state x_pl as a degenerate arc (range (0, 0)).

    Args:
        q: configuration (4,), foot on the ground.
        v: velocity (4,), foot at rest.
    """

    def __init__(self, q: np.ndarray, v: np.ndarray) -> None:
        self._q = np.array(q, dtype=float)
        self._v = np.array(v, dtype=float)

    @property
    def range(self) -> tuple[float, float]:
        return (0.0, 0.0)

    def state(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        return self._q.copy(), self._v.copy()


def reference_coefficients(
    sigma: float, sigma_dot: float, t_b: float, free: np.ndarray
) -> np.ndarray:
    """Coefficients of s(t) in t (lowest degree first) meeting x_pl at 0 and rest at -T_b.

    s(0) = sigma, sdot(0) = sigma_dot, sdot(-T_b) = sddot(-T_b) = 0; with u = t / T_b the
    coefficients c4 .. cn of u^4 .. u^n are free and c2, c3 are solved for.

    Args:
        sigma: a theta1 + theta2 at x_pl [rad].
        sigma_dot: a theta1dot + theta2dot at x_pl [rad/s].
        t_b: duration T_b [s].
        free: c4 .. cn [rad] (empty for a cubic).
    """
    free = np.asarray(free, dtype=float)
    degree = 3 + free.size
    k = np.arange(degree + 1)
    c = np.zeros(degree + 1)
    c[0], c[1], c[4:] = sigma, sigma_dot * t_b, free
    first = k * (-1.0) ** (k - 1)
    second = k * (k - 1) * (-1.0) ** (k - 2)
    block = np.array([[first[2], first[3]], [second[2], second[3]]])
    c[2:4] = np.linalg.solve(block, -np.array([first @ c, second @ c]))
    return c / t_b**k


class ReducedStance:
    """Output-zeroed stance dynamics of h_tdb in (theta1, theta1dot), from crba and nle: the
    reduced model phase B's backward shooting integrates (section 5.2.1).

    With the foot pinned (Jacobian [I 0], zero drift) and theta2 = s - a theta1, the theta1 row
    of eq. (6) gives (M22 - a M23) theta1ddot = -h2 - M23 sddot; the torque is the theta2 row and
    lam the first two rows (M a + h = S tau + J^T lam). Set the output (:meth:`set_output`),
    then :meth:`evaluate` a state and read its :meth:`forces`; ``q`` and ``v`` hold the full
    state last evaluated.
    """

    def __init__(self, robot: Acrobot) -> None:
        self.model = robot.model
        self.data = robot.data
        self.q = np.zeros(4)
        self.v = np.zeros(4)

    def set_output(self, a: float, coefficients: np.ndarray) -> None:
        """The output h_tdb = a theta1 + theta2 - s(t), s's coefficients lowest degree first."""
        self.a = a
        # lowest degree first, as :func:`pinhop.paper.polynomial.horner` reads them
        coefficients = np.asarray(coefficients, dtype=float)
        self.s0 = [float(c) for c in coefficients]
        self.s1 = [float(c) for c in npoly.polyder(coefficients)]
        self.s2 = [float(c) for c in npoly.polyder(coefficients, 2)]

    def reference(self, t: float) -> tuple[float, float, float]:
        """(s, sdot, sddot) at t, by Horner's rule on floats (numpy's polyval costs 10 us)."""
        return horner(self.s0, t), horner(self.s1, t), horner(self.s2, t)

    def evaluate(self, t: float, theta1: float, theta1_dot: float) -> tuple[float, float]:
        """(theta1ddot, theta2ddot); leaves q, v, M and h for :meth:`forces`."""
        a = self.a
        s, s_dot, s_ddot = self.reference(t)
        self.q[2] = theta1
        self.q[3] = s - a * theta1
        self.v[2] = theta1_dot
        self.v[3] = s_dot - a * theta1_dot
        self.mass = pin.crba(self.model, self.data, self.q)
        self.bias = pin.nonLinearEffects(self.model, self.data, self.q, self.v)
        decoupling = self.mass[2, 2] - a * self.mass[2, 3]
        if abs(decoupling) < 1e-6:
            raise SingularityError(
                f"M22 - a M23 = {decoupling:.2e} at q={self.q}, a={a}: relative degree lost"
            )
        acc1 = -(self.bias[2] + self.mass[2, 3] * s_ddot) / decoupling
        return acc1, s_ddot - a * acc1

    def forces(self, acc1: float, acc2: float) -> tuple[float, float, float]:
        """(tau, lam_x, lam_z) at the last evaluated state."""
        m, h = self.mass, self.bias
        tau = m[2, 3] * acc1 + m[3, 3] * acc2 + h[3]
        return tau, m[0, 2] * acc1 + m[0, 3] * acc2 + h[0], m[1, 2] * acc1 + m[1, 3] * acc2 + h[1]

    def rhs(self, t: float, y: np.ndarray) -> tuple[float, float]:
        """d/dt (theta1, theta1dot) at t (an ODE right-hand side for ``solve_ivp``)."""
        return (y[1], self.evaluate(t, y[0], y[1])[0])


@dataclass(frozen=True)
class _Limits:
    """Bounds the plan keeps, margins included: lam_z, mu, |tau| and point clearance."""

    lambda_min: float
    mu: float
    torque: float
    clearance: float
    weight: float
    torque_limit: float

    def hinges(self, tau: float, lam_x: float, lam_z: float, heights: tuple[float, float]):
        """Violations scaled to [-]: lam_z, both cone sides, torque, elbow and tip heights."""
        return (
            max(0.0, self.lambda_min - lam_z) / self.weight,
            max(0.0, lam_x - self.mu * lam_z) / self.weight,
            max(0.0, -lam_x - self.mu * lam_z) / self.weight,
            max(0.0, abs(tau) - self.torque) / self.torque_limit,
            max(0.0, self.clearance - heights[0]),
            max(0.0, self.clearance - heights[1]),
        )


class _Shooting:
    """Residuals of the multiple-shooting form of the phase-B problem (module docstring)."""

    def __init__(
        self,
        robot: Acrobot,
        target: TakeoffArc,
        limits: _Limits,
        degree: int,
        n_nodes: int,
        samples: int,
        penalty_weight: float,
        rtol: float,
    ) -> None:
        self.robot = robot
        self.target = target
        self.limits = limits
        self.n_free = degree - 3
        self.n_nodes = n_nodes
        self.samples = samples
        self.weight = penalty_weight / math.sqrt(n_nodes * samples)
        self.rtol = rtol
        self.reduced = ReducedStance(robot)
        low, high = target.range
        self.arc_free = high > low
        self.evaluations = 0
        params = robot.params
        self._lengths = (params.l1, params.l2)

    def unpack(self, x: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray, float]:
        """(a, T_b, free coefficients, nodes (n_nodes, 2), arc parameter)."""
        nf = self.n_free
        nodes = x[2 + nf : 2 + nf + 2 * self.n_nodes].reshape(self.n_nodes, 2)
        arc = float(x[-1]) if self.arc_free else self.target.range[0]
        return float(x[0]), float(x[1]), x[2 : 2 + nf], nodes, arc

    def output(self, a: float, t_b: float, free: np.ndarray, arc: float):
        """x_pl and the coefficients of s(t) for these variables."""
        q_pl, v_pl = self.target.state(arc)
        sigma = a * q_pl[2] + q_pl[3]
        sigma_dot = a * v_pl[2] + v_pl[3]
        return q_pl, v_pl, reference_coefficients(sigma, sigma_dot, t_b, free)

    def heights(self, theta1: float, theta2: float) -> tuple[float, float]:
        l1, l2 = self._lengths
        elbow = l1 * math.sin(theta1)
        return elbow, elbow + l2 * math.sin(theta1 + theta2)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        self.evaluations += 1
        a, t_b, free, nodes, arc = self.unpack(x)
        q_pl, v_pl, coefficients = self.output(a, t_b, free, arc)
        red = self.reduced
        red.set_output(a, coefficients)
        bounds = np.linspace(-t_b, 0.0, self.n_nodes + 1)
        ends = np.vstack([nodes, [q_pl[2], v_pl[2]]])
        defects = np.zeros((self.n_nodes, 2))
        hinges = []
        try:
            for k in range(self.n_nodes):
                sol = solve_ivp(
                    red.rhs,
                    (bounds[k + 1], bounds[k]),
                    ends[k + 1],
                    method="DOP853",
                    rtol=self.rtol,
                    atol=self.rtol,
                    dense_output=True,
                )
                defects[k] = sol.y[:, -1] - ends[k]
                ts = np.linspace(bounds[k], bounds[k + 1], self.samples, endpoint=False)
                for t, (theta1, theta1_dot) in zip(ts, sol.sol(ts).T, strict=True):
                    acc = red.evaluate(t, theta1, theta1_dot)
                    heights = self.heights(theta1, red.q[3])
                    hinges.append(self.limits.hinges(*red.forces(*acc), heights))
        except SingularityError:
            return np.full(3 + 2 * self.n_nodes + 6 * self.n_nodes * self.samples, 1e3)
        theta1_0, rate_0 = nodes[0]
        red.q[2] = theta1_0
        red.q[3] = horner(red.s0, -t_b) - a * theta1_0
        com_offset = pin.centerOfMass(red.model, red.data, red.q)[0]
        return np.concatenate(
            [[com_offset, rate_0, -a * rate_0], defects.ravel(), self.weight * np.ravel(hinges)]
        )

    def sparsity(self) -> np.ndarray:
        """Which residuals each variable moves (for grouped finite differences)."""
        n, nf = self.n_nodes, self.n_free
        n_globals = 2 + nf
        pattern = np.zeros((3 + 2 * n + 6 * n * self.samples, n_globals + 2 * n + self.arc_free))
        pattern[:, :n_globals] = 1.0
        pattern[:, n_globals + 2 * n :] = 1.0
        pattern[:3, n_globals : n_globals + 2] = 1.0
        hinge_rows = 6 * self.samples
        for j in range(n):
            columns = slice(n_globals + 2 * j, n_globals + 2 * j + 2)
            pattern[3 + 2 * j : 5 + 2 * j, columns] = 1.0  # segment j ends at node j
            if j >= 1:  # segment j - 1 starts at node j
                pattern[3 + 2 * (j - 1) : 5 + 2 * (j - 1), columns] = 1.0
                first = 3 + 2 * n + hinge_rows * (j - 1)
                pattern[first : first + hinge_rows, columns] = 1.0
        return pattern

    def seed(self, a: float, t_b: float, free: np.ndarray, arc: float) -> np.ndarray | None:
        """Variables with the nodes on a cubic from an equilibrium of s(-T_b) to x_pl."""
        q_pl, v_pl, coefficients = self.output(a, t_b, free, arc)
        sigma_eq = float(np.polynomial.Polynomial(coefficients)(-t_b))
        theta1_eq = _equilibrium_theta1(self.robot, a, sigma_eq, q_pl[2])
        if theta1_eq is None:
            return None
        curve = CubicHermiteSpline([-1.0, 0.0], [theta1_eq, q_pl[2]], [0.0, v_pl[2] * t_b])
        u = np.linspace(-1.0, 0.0, self.n_nodes + 1)[:-1]
        nodes = np.column_stack([curve(u), curve(u, 1) / t_b])
        tail = [arc] if self.arc_free else []
        return np.concatenate([[a, t_b], free, nodes.ravel(), tail])


def _equilibrium_theta1(robot: Acrobot, a: float, sigma: float, near: float) -> float | None:
    """theta1 in (0, pi) with a theta1 + theta2 = sigma and the CoM above the foot, or None."""
    model, data = robot.model, robot.data

    def com(theta1: float) -> np.ndarray:
        return pin.centerOfMass(model, data, np.array([0.0, 0.0, theta1, sigma - a * theta1]))

    grid = np.linspace(0.02, math.pi - 0.02, 157)
    offsets = [com(x)[0] for x in grid]
    roots = [
        brentq(lambda x: com(x)[0], grid[k], grid[k + 1], xtol=1e-14)
        for k in range(grid.size - 1)
        if offsets[k] * offsets[k + 1] < 0.0
    ]
    roots = [x for x in roots if com(x)[2] > 0.0]
    return min(roots, key=lambda x: abs(x - near)) if roots else None


def _decoupling_interval(robot: Acrobot, margin: float = 0.95) -> tuple[float, float]:
    """The a around 0 for which M22 - a M23 != 0 at every theta2 (scaled by ``margin``)."""
    ratio_list = []
    for theta2 in np.linspace(-math.pi, math.pi, 721):
        m = robot.mass_matrix(np.array([0.0, 0.0, 0.0, theta2]))
        if abs(m[2, 3]) > 1e-12:
            ratio_list.append(m[2, 2] / m[2, 3])
    ratios = np.array(ratio_list)
    low = ratios[ratios < 0].max() if np.any(ratios < 0) else -10.0
    high = ratios[ratios > 0].min() if np.any(ratios > 0) else 10.0
    return margin * low, margin * high
