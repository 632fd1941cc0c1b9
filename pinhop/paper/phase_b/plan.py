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
  :func:`pinhop.paper.outputs.output_zeroing_torque` and :func:`pinhop.contact.stance_dynamics` (the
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
does not reach them through h alone), passed through the stance QP
(:class:`pinhop.control.qp.StanceQP`) as a filter for lam_z >= lam_min, the friction cone and the
torque limit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from pinhop.contact.laws import stance_dynamics
from pinhop.errors import PlanningError, SingularityError
from pinhop.paper.outputs import (
    LinearOutput,
    PolynomialReference,
    output_zeroing_torque,
)
from pinhop.paper.phase_b.shooting import (
    COEFFICIENT_BOUND,
    PHASE_B_LAMBDA_MIN_FRACTION,
    TakeoffArc,
    TakeoffPoint,
    _decoupling_interval,
    _Limits,
    _Shooting,
)
from pinhop.paper.polynomial import horner
from pinhop.robot.model import Acrobot

__all__ = ["PhaseBPlan", "plan_phase_b"]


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
        lambda_min: lam_z bound [N]; default ``PHASE_B_LAMBDA_MIN_FRACTION`` m g.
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
    lambda_min = PHASE_B_LAMBDA_MIN_FRACTION * weight if lambda_min is None else lambda_min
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
    red.q[3] = horner(red.s0, -t_b) - a * theta1
    com_offset = pin.centerOfMass(red.model, red.data, red.q)[0]
    return float(abs(com_offset) + math.hypot(rate1, a * rate1))
