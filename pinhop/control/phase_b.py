"""Phase B of section 5.2.1: the path from the balanced equilibrium x_eq to the take-off state x_pl.

The paper's problem: find the weight a, the polynomial s(t) and the duration T_b such that the
output h_tdb = a theta1 + theta2 - s(t), zeroed by the output-zeroing torque (11) while the
stance dynamics (6) are integrated BACKWARD in time from x_pl at t = 0, ends at t = -T_b in an
equilibrium at rest: minimise J = |x_g(-T_b)| + |thetadot(-T_b)| + P, with x_g the CoM's
horizontal offset from the foot, and take theta_eq = theta(-T_b) as phase A's target.

What we changed, and why:

- s(t) must agree with x_pl at t = 0, else h_tdb is not zero there: s(0) = a theta1 + theta2
  and sdot(0) = a theta1dot + theta2dot at x_pl. Rest at -T_b needs theta2dot = sdot - a
  theta1dot = 0 with theta1dot = 0, i.e. sdot(-T_b) = 0; we also ask sddot(-T_b) = 0, so that
  x_eq is an instantaneous rest point of the closed loop (the torque starts at the balance
  torque G2, no jump). With u = t / T_b in [-1, 0] and s = sum_k c_k u^k of degree n, these four
  linear conditions fix c0, c1 (from x_pl) and c2, c3 (solved from c4 .. cn): the free
  coefficients are c4 .. cn (two for the paper's quintic). The paper's printed quintic
  s(t) = 1.1 + 1.9 t + 0.6 t^2 - 1.1 t^4 + 0.6 t^5 has sdot(-1.4) = 23.8 rad/s, so it cannot end
  at rest (see :func:`paper_reference_rate`).
- P = inf for lam_z < 0 is no use to a gradient method. P is a smooth penalty: squared hinges
  of lam_z >= (1 + margin) lam_min, |lam_x| <= (1 - margin) mu lam_z, |tau| <= (1 - margin)
  tau_max and elbow and tip at least ``clearance`` above the ground, sampled along the path.
  The margin leaves the closed loop room to correct.
- Single backward shooting over T_b through the unstable zero dynamics (the equilibria are
  saddles) rarely lands on a rest point from a generic start. We keep the backward
  integration from x_pl but split it at ``n_nodes`` nodes (multiple shooting): each segment is
  integrated backward from its right node, its left end must meet the next node (defects are
  residuals), and node 0 is x(-T_b). The variables are a, T_b, c4 .. cn, the nodes and the arc
  parameter of x_pl on U_dC; the residuals are x_g(-T_b), thetadot(-T_b), the defects and the
  penalty hinges; scipy's trust-region-reflective least squares (a gradient method with bounds)
  solves it from several seeded starts. With every defect at zero this is the paper's backward
  integration. Each segment is then re-integrated backward from its right node with
  :func:`pinhop.outputs.output_zeroing_torque` and :func:`pinhop.contact.stance_dynamics` (the
  plan's reference; node mismatch reported as ``max_defect``), J is reported from it, and
  J of one backward integration over the whole T_b from the same variables is reported too
  (``single_shooting_cost``, the paper's formulation).
- Inside the optimiser the output-zeroed stance dynamics are evaluated in reduced form, from
  Pinocchio's crba and nle with the foot Jacobian [I 0] eliminated (same equations, about 15
  times cheaper than the general output machinery; a test checks they agree).

The closed loop (:class:`PhaseBController`) tracks the plan forward from x_eq: the stabilised
output-zeroing torque of the same time-varying output (hddot = -k1 h - k2 hdot), plus a
transversal correction -K(t) (x - x*(t)) from a finite-horizon time-varying LQR on the
linearisation of that closed loop along the plan (the zero dynamics are unstable and the torque
does not reach them through h alone), passed through the stance QP (:class:`pinhop.qp.StanceQP`)
as a filter for lam_z >= lam_min, the friction cone and the torque limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq, least_squares

from pinhop.contact import stance_dynamics
from pinhop.errors import ControllerError, InfeasibleError, PlanningError, SingularityError
from pinhop.hybrid import Controller
from pinhop.model import Acrobot
from pinhop.outputs import (
    LinearOutput,
    PolynomialReference,
    affine_dynamics,
    lie_derivatives,
    output_zeroing_torque,
    stabilised_torque,
)
from pinhop.qp import SolverError, StanceQP, stance_affine
from pinhop.trajectory import Event

__all__ = [
    "DEFAULT_LAMBDA_MIN_FRACTION",
    "PAPER_REFERENCE",
    "PhaseBController",
    "PhaseBPlan",
    "TakeoffArc",
    "TakeoffPoint",
    "paper_reference_rate",
    "plan_phase_b",
    "reference_coefficients",
]

DEFAULT_LAMBDA_MIN_FRACTION = 0.05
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


def _horner(coefficients: list[float], t: float) -> float:
    """Polynomial value at t, coefficients highest degree first."""
    value = 0.0
    for c in coefficients:
        value = value * t + c
    return value


class _ReducedStance:
    """Output-zeroed stance dynamics of h_tdb in (theta1, theta1dot), from crba and nle.

    With the foot pinned (Jacobian [I 0], zero drift) and theta2 = s - a theta1, the theta1 row
    of eq. (6) gives (M22 - a M23) theta1ddot = -h2 - M23 sddot; the torque is the theta2 row and
    lam the first two rows (M a + h = S tau + J^T lam).
    """

    def __init__(self, robot: Acrobot) -> None:
        self.model = robot.model
        self.data = robot.data
        self.q = np.zeros(4)
        self.v = np.zeros(4)

    def set_output(self, a: float, coefficients: np.ndarray) -> None:
        self.a = a
        highest_first = np.asarray(coefficients, dtype=float)[::-1]
        self.s0 = [float(c) for c in highest_first]
        self.s1 = [float(c) for c in np.polyder(highest_first)]
        self.s2 = [float(c) for c in np.polyder(highest_first, 2)]

    def reference(self, t: float) -> tuple[float, float, float]:
        """(s, sdot, sddot) at t, by Horner's rule on floats (numpy's polyval costs 10 us)."""
        return _horner(self.s0, t), _horner(self.s1, t), _horner(self.s2, t)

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
        self.reduced = _ReducedStance(robot)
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
        red.q[3] = _horner(red.s0, -t_b) - a * theta1_0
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


@dataclass(frozen=True)
class PhaseBPlan:
    """The planned phase B: h_tdb = a theta1 + theta2 - s(t) on t in [-T_b, 0].

    Attributes:
        a: weight of theta1 in h_tdb [-].
        coefficients: s(t) coefficients in t [s], lowest degree first [rad].
        t_b: duration T_b [s].
        arc_parameter: the position of x_pl on the take-off arc.
        q_pl: take-off configuration x_pl (4,).
        v_pl: take-off velocity (4,).
        q_eq: equilibrium configuration (4,) (foot at the origin) = q(-T_b).
        theta_eq: (theta1, theta2) of x_eq [rad], our convention.
        cost: J = |x_g(-T_b)| + |thetadot(-T_b)| + P of the verified segments.
        com_offset: x_g(-T_b), the CoM's horizontal offset from the foot at x_eq [m].
        rate_residual: |thetadot(-T_b)| [rad/s].
        penalty: P of the verified integration [-].
        max_defect: largest mismatch at the nodes of the verified segments [rad, rad/s].
        single_shooting_cost: |x_g| + |thetadot| at -T_b of one backward integration from
            x_pl over the whole T_b: the amplification of the unstable zero dynamics.
        iterations: optimiser iterations of the successful start.
        evaluations: residual evaluations over all starts.
        planning_time: wall-clock time of :func:`plan_phase_b` [s].
        starts: (seed a, seed T_b, J of the optimiser) for every start tried.
        lambda_min: lam_z bound of the closed loop [N] (the plan keeps a margin above it).
        mu: friction coefficient [-].
        t: samples of the verified segments on [-T_b, 0], at most 1 ms apart [s].
        q: configurations (N, 4).
        v: velocities (N, 4).
        tau: output-zeroing torque (N,) [N m].
        lam: contact force (N, 2) [N].
        dense: dense output of the verified segments, y(t) = (q, v) (8,).
    """

    a: float
    coefficients: np.ndarray
    t_b: float
    arc_parameter: float
    q_pl: np.ndarray
    v_pl: np.ndarray
    q_eq: np.ndarray
    theta_eq: np.ndarray
    cost: float
    com_offset: float
    rate_residual: float
    penalty: float
    max_defect: float
    single_shooting_cost: float
    iterations: int
    evaluations: int
    planning_time: float
    starts: tuple[tuple[float, float, float], ...]
    lambda_min: float
    mu: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    dense: Any

    def output(self) -> LinearOutput:
        """h_tdb with s(t) in plan time t in [-T_b, 0]."""
        return LinearOutput(self.a, PolynomialReference(self.coefficients))

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Planned (q, v) at plan time t in [-T_b, 0] [s]."""
        y = self.dense(float(np.clip(t, -self.t_b, 0.0)))
        return y[:4].copy(), y[4:].copy()

    @property
    def min_normal_force(self) -> float:
        """Smallest planned lam_z [N]."""
        return float(self.lam[:, 1].min())

    @property
    def max_friction_ratio(self) -> float:
        """Largest planned |lam_x| / lam_z [-]."""
        return float(np.max(np.abs(self.lam[:, 0]) / self.lam[:, 1]))


def plan_phase_b(
    robot: Acrobot,
    target: TakeoffArc | tuple[np.ndarray, np.ndarray],
    lambda_min: float | None = None,
    mu: float = 1.0,
    margin: float = 0.1,
    clearance: float = 0.02,
    degree: int = 5,
    n_nodes: int = 6,
    samples: int = 32,
    t_b_bounds: tuple[float, float] = (0.5, 3.0),
    seeds: tuple[tuple[float, float], ...] = ((-2.65, 1.4), (-1.0, 1.4), (0.5, 1.0), (1.5, 2.0)),
    penalty_weight: float = 10.0,
    tolerance: float = 1e-7,
    max_nfev: int = 40,
    rtol: float = 1e-10,
    sparse: bool = True,
) -> PhaseBPlan:
    """Plan phase B (section 5.2.1) from x_eq to a take-off state x_pl.

    Starts are tried in order until one reaches J below ``tolerance``; the best is kept.

    Args:
        robot: the acrobot.
        target: a take-off arc (``range`` and ``state(u)``, e.g. the lift-off plan's U_dC) or
            one state (q, v).
        lambda_min: lam_z bound [N]; default ``DEFAULT_LAMBDA_MIN_FRACTION`` m g.
        mu: friction coefficient [-].
        margin: the plan keeps lam_z >= (1 + margin) lam_min, |lam_x| <= (1 - margin) mu lam_z
            and |tau| <= (1 - margin) tau_max [-].
        clearance: elbow and tip height kept above the ground [m].
        degree: degree n of s(t) (>= 4; n - 3 free coefficients).
        n_nodes: multiple-shooting segments.
        samples: penalty samples per segment.
        t_b_bounds: bounds on T_b [s].
        seeds: starting (a, T_b) pairs, free coefficients zero.
        penalty_weight: weight of the penalty hinges [-].
        tolerance: J below which a start counts as converged.
        max_nfev: iteration cap of each start.
        rtol: integrator tolerance (relative and absolute).
        sparse: group the finite differences by the residuals' sparsity (each node moves only
            its two segments), about a third fewer evaluations per iteration.

    Raises:
        PlanningError: bad settings, or no start converged (the message gives the best J).
    """
    started = time.perf_counter()
    if isinstance(target, tuple):
        target = TakeoffPoint(*target)
    _check_settings(mu, margin, degree, n_nodes, t_b_bounds)
    _check_target(robot, target)
    weight = robot.weight
    lambda_min = DEFAULT_LAMBDA_MIN_FRACTION * weight if lambda_min is None else lambda_min
    if not (math.isfinite(lambda_min) and lambda_min >= 0.0):
        raise PlanningError(f"{lambda_min=}, expected a finite bound >= 0 [N]")
    limits = _Limits(
        lambda_min=(1.0 + margin) * lambda_min,
        mu=(1.0 - margin) * mu,
        torque=(1.0 - margin) * robot.torque_limit,
        clearance=clearance,
        weight=weight,
        torque_limit=robot.torque_limit,
    )
    shooting = _Shooting(robot, target, limits, degree, n_nodes, samples, penalty_weight, rtol)
    a_low, a_high = _decoupling_interval(robot)
    arc_low, arc_high = target.range
    lower = [a_low, t_b_bounds[0]] + [-COEFFICIENT_BOUND] * (degree - 3) + [0.0, -20.0] * n_nodes
    upper = [a_high, t_b_bounds[1]] + [COEFFICIENT_BOUND] * (degree - 3) + [math.pi, 20.0] * n_nodes
    if shooting.arc_free:
        lower.append(arc_low)
        upper.append(arc_high)
    sparsity = shooting.sparsity() if sparse else None
    starts, best = [], None
    for seed_a, seed_t_b in seeds:
        x0 = shooting.seed(
            float(np.clip(seed_a, a_low, a_high)),
            float(np.clip(seed_t_b, *t_b_bounds)),
            np.zeros(degree - 3),
            0.5 * (arc_low + arc_high),
        )
        if x0 is None:
            starts.append((seed_a, seed_t_b, math.inf))
            continue
        result = least_squares(
            shooting.residuals,
            np.clip(x0, lower, upper),
            bounds=(lower, upper),
            diff_step=1e-7,
            max_nfev=max_nfev,
            jac_sparsity=sparsity,
        )
        cost = _cost(result.fun)
        starts.append((seed_a, seed_t_b, cost))
        if best is None or cost < best[0]:
            best = (cost, result)
        if cost < tolerance:
            break
    if best is None or best[0] >= tolerance:
        detail = "no start found an equilibrium" if best is None else f"best J = {best[0]:.3e}"
        raise PlanningError(
            f"phase B did not converge ({detail}, tolerance {tolerance:g}) from the seeds "
            f"{seeds}; starts (a, T_b, J): {starts}"
        )
    return _verified_plan(
        robot,
        shooting,
        best[1].x,
        penalty_weight,
        iterations=int(best[1].njev),
        started=started,
        starts=tuple(starts),
        lambda_min=lambda_min,
        mu=mu,
    )


def _check_settings(
    mu: float, margin: float, degree: int, n_nodes: int, t_b_bounds: tuple[float, float]
) -> None:
    checks = {
        "mu": (mu, mu > 0, "> 0 (math.inf for no slip)"),
        "margin": (margin, 0.0 <= margin < 1.0, "in [0, 1)"),
        "degree": (degree, isinstance(degree, int) and degree >= 4, "an integer >= 4"),
        "n_nodes": (n_nodes, isinstance(n_nodes, int) and n_nodes >= 1, "an integer >= 1"),
        "t_b_bounds": (t_b_bounds, 0.0 < t_b_bounds[0] < t_b_bounds[1], "0 < low < high [s]"),
    }
    for name, (value, ok, expected) in checks.items():
        if not ok:
            raise PlanningError(f"{name}={value!r}, expected {expected}")


def _check_target(robot: Acrobot, target: TakeoffArc) -> None:
    """Raise PlanningError unless target is an arc of stance states (foot pinned at the origin)."""
    if not (hasattr(target, "range") and callable(getattr(target, "state", None))):
        raise PlanningError(
            f"target of type {type(target).__name__}, expected a take-off arc (range, state(u)) "
            "such as the lift-off plan's arc, or a state (q, v)"
        )
    low, high = target.range
    if not (math.isfinite(low) and math.isfinite(high) and low <= high):
        raise PlanningError(f"arc range ({low}, {high}), expected finite low <= high")
    q, v = target.state(low)
    q, v = robot.check_q(q), robot.check_v(v)
    if np.abs(q[:2]).max() > 1e-9 or np.abs(v[:2]).max() > 1e-9:
        raise PlanningError(
            f"take-off state with foot at {q[:2]} moving at {v[:2]}, expected a stance state "
            "with the foot at rest at the origin"
        )


def _cost(residuals: np.ndarray) -> float:
    """J = |x_g| + |thetadot| + P (with the defects, which are zero at a solution)."""
    return float(abs(residuals[0]) + np.linalg.norm(residuals[1:3]) + np.sum(residuals[3:] ** 2))


class _PiecewiseDense:
    """y(t) = (q, v) from the dense outputs of consecutive segments [bounds[k], bounds[k + 1]]."""

    def __init__(self, bounds: np.ndarray, pieces: list[Any]) -> None:
        self.bounds = bounds
        self.pieces = pieces

    def __call__(self, t: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(self.bounds, t, side="right") - 1, 0, len(self.pieces) - 1))
        return self.pieces[k](t)


def _verified_plan(
    robot: Acrobot,
    shooting: _Shooting,
    x: np.ndarray,
    penalty_weight: float,
    *,
    iterations: int,
    started: float,
    starts: tuple[tuple[float, float, float], ...],
    lambda_min: float,
    mu: float,
) -> PhaseBPlan:
    """Re-integrate every segment backward from its right node with the library's output zeroing
    and stance dynamics, and sample the plan every 1 ms (``started``: the planner's start on
    ``time.perf_counter`` [s]; the other keywords are the plan's fields)."""
    a, t_b, free, nodes, arc = shooting.unpack(x)
    q_pl, v_pl, coefficients = shooting.output(a, t_b, free, arc)
    output = LinearOutput(a, PolynomialReference(coefficients))
    reference = output.reference

    def torque(t: float, y: np.ndarray) -> float:
        return output_zeroing_torque(robot, output, y[:4], y[4:], t, "stance")

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[4:], stance_dynamics(robot, y[:4], y[4:], torque(t, y)).a])

    def node_state(t: float, theta1: float, theta1_dot: float) -> np.ndarray:
        s, s_dot, _ = reference(t)
        return np.array(
            [0.0, 0.0, theta1, s - a * theta1, 0.0, 0.0, theta1_dot, s_dot - a * theta1_dot]
        )

    bounds = np.linspace(-t_b, 0.0, shooting.n_nodes + 1)
    states = [node_state(t, *node) for t, node in zip(bounds[:-1], nodes, strict=True)]
    states.append(np.concatenate([q_pl, v_pl]))
    pieces, defect = [], 0.0
    for k in range(shooting.n_nodes):
        sol = solve_ivp(
            rhs,
            (bounds[k + 1], bounds[k]),
            states[k + 1],
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
            dense_output=True,
        )
        if sol.status != 0:
            raise PlanningError(f"verification of phase-B segment {k} failed: {sol.message}")
        defect = max(defect, float(np.abs(sol.y[:, -1] - states[k]).max()))
        pieces.append(sol.sol)
    dense = _PiecewiseDense(bounds, pieces)
    ts = np.linspace(-t_b, 0.0, max(2, math.ceil(t_b / 1e-3) + 1))
    ys = np.array([dense(t) for t in ts])
    taus = np.array([torque(t, y) for t, y in zip(ts, ys, strict=True)])
    lams = np.array(
        [stance_dynamics(robot, y[:4], y[4:], tau).lam for y, tau in zip(ys, taus, strict=True)]
    )
    hinges = np.array(
        [
            shooting.limits.hinges(tau, lam[0], lam[1], shooting.heights(y[2], y[3]))
            for tau, lam, y in zip(taus, lams, ys, strict=True)
        ]
    )
    penalty = float(penalty_weight**2 * np.mean(np.sum(hinges**2, axis=1)))
    q_eq = states[0][:4].copy()
    com_offset = float(robot.com(q_eq)[0] - q_eq[0])
    rate = float(np.linalg.norm(states[0][6:]))
    return PhaseBPlan(
        a=a,
        coefficients=coefficients,
        t_b=t_b,
        arc_parameter=arc,
        q_pl=q_pl,
        v_pl=v_pl,
        q_eq=q_eq,
        theta_eq=q_eq[2:].copy(),
        cost=abs(com_offset) + rate + penalty,
        com_offset=com_offset,
        rate_residual=rate,
        penalty=penalty,
        max_defect=defect,
        single_shooting_cost=_single_shooting_cost(shooting, a, coefficients, t_b, q_pl, v_pl),
        iterations=iterations,
        evaluations=shooting.evaluations,
        planning_time=time.perf_counter() - started,
        starts=starts,
        lambda_min=lambda_min,
        mu=mu,
        t=ts,
        q=ys[:, :4],
        v=ys[:, 4:],
        tau=taus,
        lam=lams,
        dense=dense,
    )


def _single_shooting_cost(
    shooting: _Shooting,
    a: float,
    coefficients: np.ndarray,
    t_b: float,
    q_pl: np.ndarray,
    v_pl: np.ndarray,
) -> float:
    """|x_g| + |thetadot| at -T_b of ONE backward integration from x_pl (the paper's shooting):
    it shows how much the unstable zero dynamics amplify integration errors (inf if it fails)."""
    red = shooting.reduced
    red.set_output(a, coefficients)
    try:
        sol = solve_ivp(
            red.rhs, (0.0, -t_b), [q_pl[2], v_pl[2]], method="DOP853", rtol=1e-12, atol=1e-12
        )
    except SingularityError:
        return math.inf
    if sol.status != 0:
        return math.inf
    theta1, rate1 = sol.y[:, -1]
    red.q[2] = theta1
    red.q[3] = _horner(red.s0, -t_b) - a * theta1
    com_offset = pin.centerOfMass(red.model, red.data, red.q)[0]
    return float(abs(com_offset) + math.hypot(rate1, a * rate1))


class PhaseBController:
    """Tracks a phase-B plan forward from x_eq to x_pl (stance), then hands over.

    The torque makes hddot = -k1 h - k2 hdot + L_g L_f h u for h_tdb in plan time
    t_p = t - t_start - T_b, with the transversal correction u = -K(t_p) (x - x*(t_p)) on
    x = (theta1, theta2, theta1dot, theta2dot): K is the finite-horizon LQR gain of the
    linearisation of that closed loop along the plan (Riccati equation integrated backward from
    K(0) with weight ``final_weights``). With ``use_qp`` the torque comes from
    :class:`pinhop.qp.StanceQP` with this desired output acceleration, which keeps lam_z >=
    lam_min, the friction cone and the torque limit; without it, from
    :func:`pinhop.outputs.stabilised_torque` plus u.

    Measured on the stand-in plan of ``tests/test_phase_b.py`` (T_b = 0.72 s, mu = 1): from x_eq
    the x_pl error is 1e-11 rad; from x_eq off by 0.05 deg and 1e-3 rad/s it is 2.4e-4 rad
    (2.9e-3 rad with the output feedback alone); from 12 seeded starts off by up to 0.1 deg and
    2e-3 rad/s, at most 0.018 deg; off by up to 0.5 deg and 1e-2 rad/s, 0.03 to 0.55 deg, with
    the QP's cone bound active for much of the motion (without the QP, four of six slipped).

    Args:
        robot: the acrobot.
        plan: the phase-B plan.
        k1: output stiffness [1/s^2].
        k2: output damping [1/s].
        state_weights: LQR weights on the state error along the plan (4,).
        final_weights: LQR weights on the state error at x_pl (4,).
        torque_weight: LQR weight on the correction torque [1/(N m)^2].
        grid_step: spacing of the linearisation grid [s].
        use_qp: filter the torque through the stance QP.
        bound_margin: the QP keeps lam_z >= (1 + bound_margin) lam_min and |lam_x| <=
            (1 - bound_margin) mu lam_z, so that an active bound is strictly inside the
            simulator's slip surface and the plan's lam_min [-].
        t_start: simulation time at which phase B starts (x_eq) [s].
        then: controller for t > t_start + T_b and for flight (e.g. the lift-off controller).
    """

    def __init__(
        self,
        robot: Acrobot,
        plan: PhaseBPlan,
        k1: float = 100.0,
        k2: float = 20.0,
        state_weights: tuple[float, float, float, float] = (1.0, 1.0, 0.1, 0.1),
        final_weights: tuple[float, float, float, float] = (1e5, 1e5, 1e3, 1e3),
        torque_weight: float = 1.0,
        grid_step: float = 0.01,
        use_qp: bool = True,
        bound_margin: float = 0.05,
        t_start: float = 0.0,
        then: Controller | None = None,
    ) -> None:
        if not (k1 > 0 and k2 > 0):
            raise ControllerError(f"{k1=}, {k2=}, expected positive output gains")
        if not torque_weight > 0:
            raise ControllerError(f"{torque_weight=}, expected a positive weight")
        self.robot = robot
        self.plan = plan
        self.k1 = float(k1)
        self.k2 = float(k2)
        self.t_start = float(t_start)
        self.then = then
        self.output = plan.output()
        self.qp = (
            StanceQP(
                robot,
                lambda_min=(1.0 + bound_margin) * plan.lambda_min,
                mu=(1.0 - bound_margin) * plan.mu,
                max_iter=2000,
            )
            if use_qp
            else None
        )
        self.active_log: list[tuple[float, tuple[str, ...]]] = []
        self.qp_iterations: list[int] = []
        self.solver_fallbacks = 0
        self.infeasible_states = 0
        n = max(2, math.ceil(plan.t_b / grid_step) + 1)
        self.grid = np.linspace(-plan.t_b, 0.0, n)
        self.gains = self._lqr_gains(
            np.diag(state_weights), np.diag(final_weights), float(torque_weight)
        )

    @property
    def t_end(self) -> float:
        """Simulation time at which x_pl is reached [s]."""
        return self.t_start + self.plan.t_b

    def _closed_loop(self, t: float, x: np.ndarray) -> np.ndarray:
        """xdot of the stance dynamics under the stabilised output-zeroing torque."""
        q = np.array([0.0, 0.0, x[0], x[1]])
        v = np.array([0.0, 0.0, x[2], x[3]])
        tau = stabilised_torque(self.robot, self.output, q, v, t, "stance", self.k1, self.k2)
        return np.concatenate([x[2:], stance_dynamics(self.robot, q, v, tau).a[2:]])

    def _linearisation(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the closed loop at the planned state (central differences in x)."""
        q, v = self.plan.state(t)
        x = np.concatenate([q[2:], v[2:]])
        step = 1e-6
        columns = []
        for k in range(4):
            dx = np.zeros(4)
            dx[k] = step
            columns.append(
                (self._closed_loop(t, x + dx) - self._closed_loop(t, x - dx)) / (2 * step)
            )
        b = affine_dynamics(self.robot, q, v, "stance")[1]
        return np.column_stack(columns), np.concatenate([[0.0, 0.0], b[2:]])

    def _lqr_gains(self, weights: np.ndarray, final: np.ndarray, torque_weight: float):
        """K(t) on the grid from the Riccati equation integrated backward from t = 0."""
        pairs = [self._linearisation(t) for t in self.grid]
        a_grid = np.array([p[0] for p in pairs])
        b_grid = np.array([p[1] for p in pairs])

        def interpolate(grid_values: np.ndarray, t: float) -> np.ndarray:
            k = int(np.clip(np.searchsorted(self.grid, t) - 1, 0, self.grid.size - 2))
            w = (t - self.grid[k]) / (self.grid[k + 1] - self.grid[k])
            return (1.0 - w) * grid_values[k] + w * grid_values[k + 1]

        def riccati(t: float, p_flat: np.ndarray) -> np.ndarray:
            p = p_flat.reshape(4, 4)
            a = interpolate(a_grid, t)
            pb = p @ interpolate(b_grid, t)
            return -(a.T @ p + p @ a - np.outer(pb, pb) / torque_weight + weights).ravel()

        sol = solve_ivp(
            riccati,
            (0.0, self.grid[0]),
            final.ravel(),
            t_eval=self.grid[::-1],
            rtol=1e-8,
            atol=1e-8,
        )
        if sol.status != 0:
            raise ControllerError(f"Riccati integration of phase B failed: {sol.message}")
        p_grid = sol.y.T[::-1].reshape(-1, 4, 4)
        return np.einsum("nij,nj->ni", p_grid, b_grid) / torque_weight

    def gain(self, t_plan: float) -> np.ndarray:
        """K(t_p) (4,) [N m per rad, rad/s], linearly interpolated on the grid."""
        return np.array([np.interp(t_plan, self.grid, self.gains[:, k]) for k in range(4)])

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] (the simulator's controller interface)."""
        if phase != "stance" or t > self.t_end + 1e-9:
            if self.then is None:
                raise ControllerError(
                    f"phase B asked for a torque at t={t:.6f} s in {phase!r}: it controls the "
                    f"stance on [{self.t_start}, {self.t_end}] s only; pass then=<controller>"
                )
            return self.then.torque(t, q, v, phase)
        t_plan = float(np.clip(t - self.t_end, -self.plan.t_b, 0.0))
        q_ref, v_ref = self.plan.state(t_plan)
        error = np.concatenate([q[2:] - q_ref[2:], v[2:] - v_ref[2:]])
        correction = -float(self.gain(t_plan) @ error)
        if self.qp is None:
            return correction + stabilised_torque(
                self.robot, self.output, q, v, t_plan, "stance", self.k1, self.k2
            )
        lie = lie_derivatives(self.robot, self.output, q, v, t_plan, "stance")
        desired = -self.k1 * lie.h - self.k2 * lie.Lf_h + lie.LgLf_h * correction
        try:
            solution = self.qp.solve(
                q, v, self.output.jacobian(q, t_plan), self.output.drift(q, v, t_plan), desired
            )
        except SolverError:
            # proxsuite stalls on extreme requests (|desired| ~ 1e4, e.g. the integrator's
            # first trial step); the QP's optimum is then the clip of the unconstrained torque
            # to the closed-form feasible interval (pinhop.qp's own oracle).
            self.solver_fallbacks += 1
            interval = self.qp.torque_interval(stance_affine(self.robot, q, v))
            return float(np.clip((desired - lie.Lf2_h) / lie.LgLf_h, interval.low, interval.high))
        except InfeasibleError:
            # no torque keeps the contact here: leave it to the simulator's physics (slip or
            # lift-off) with the unconstrained torque at the torque limit
            self.infeasible_states += 1
            limit = self.qp.torque_limit
            return float(np.clip((desired - lie.Lf2_h) / lie.LgLf_h, -limit, limit))
        self.qp_iterations.append(solution.iterations)
        if solution.active:
            self.active_log.append((t, solution.active))
        return solution.tau

    def on_event(self, event: Event) -> None:
        """Pass hybrid events on to the next controller."""
        handler = getattr(self.then, "on_event", None)
        if callable(handler):
            handler(event)
