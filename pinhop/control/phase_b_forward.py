"""Phase B by forward shooting (section 5.2.1, method changed): x_eq at rest -> x_pl -> lift-off.

Purpose kept from the paper: from the balanced equilibrium x_eq = (theta_eq, 0) reach, with
lam_z >= lam_min and |lam_x| <= mu lam_z, a state x_pl from which the lift-off stance lifts off
with the CoM velocity at phi_d and L = L_d(x_lo) (conditions A and B of section 3), so that
the flight lands in theta_td.

Why not the paper's formulation (:mod:`pinhop.control.phase_b`, h_tdb = a theta1 + theta2 -
s(t) integrated backward from x_pl on U_dC): on the default robot every U_dC arc starts with
link 2 folded back along link 1, its tip 5 cm above the ground and the elbow already turning
at 5 to 6 rad/s; reaching it from rest needs link 2 to pass under the elbow, where the tip of a
1 m link 2 on a 1 m link 1 meets the ground. Measured (phi_d = 55 deg, theta_td = (105, -10)
deg, landing rate -2 rad/s): no start of that planner converges, best J = 6.4e-3 (2 cm
clearance, T_b <= 0.8 s) and 2.4e-4 even with no clearance and no margin.

Method. The elbow torque of the whole stance from x_eq is one Bernstein polynomial of degree
n - 1 in s = t / T, tau(t) = sum_i p_i B_i(s), held at p_{n-1} after T, with p_0 = G2(theta_eq)
(the balance torque at x_eq, so the torque is continuous at the start). The stance dynamics
(6) with the foot pinned (:class:`pinhop.contact.PinnedStance`) are integrated
forward until lam_z = 0; trust-region least squares on (T, p_1 .. p_{n-1}) drive the direction
error and (L - L_d) / L_d at the predicted lift-off to zero, L_d exact for the flight planner's
path from that lift-off state, with smooth hinge penalties sampled along the stance: |tau| <=
(1 - margin) tau_max, elbow and tip at least ``clearance`` above the ground, and during phase
B (t <= t_pl = t_lo - tail) lam_z >= (1 + margin) lam_min, |lam_x| <= (1 - margin) mu lam_z and
t_pl >= ``min_duration``; after the lift-off, the flight planner's nominal path within its
torque bound and off the ground, and optionally the impulse of the touchdown it leads to
(predicted from the ballistic landing) inside a cone ``impulse_mu``. x_pl is the predicted
state at t_pl: the last ``tail`` seconds are the lift-off stance, which runs with the paper's
ideal no-slip contact (at lam_z = 0 the CoM still accelerates sideways, so no finite cone
holds there). Seeds are drawn from a seeded generator and tried in turn until one converges.

Closed loop (:class:`ForwardPhaseBController`): the planned torque plus a finite-horizon
time-varying LQR on the linearised pinned-foot stance dynamics along the plan, passed through
the stance QP (:class:`pinhop.qp.StanceQP`) during phase B (lam_z >= lam_min, the cone, the
torque limit), clipped to the torque limit in the lift-off stance. The lift-off itself is the
simulator's lam_z = 0 event, not a timer.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import least_squares
from scipy.special import comb

from pinhop.contact import PinnedStance, touchdown_impact
from pinhop.control.flight_plan import FlightPlanner, NoTouchdownError, exact_momentum
from pinhop.control.touchdown import equilibrium_theta1
from pinhop.errors import ControllerError, PlanningError
from pinhop.model import Acrobot
from pinhop.qp import StanceQP

__all__ = [
    "ForwardPhaseBController",
    "ForwardPhaseBPlan",
    "PhaseBSettings",
    "plan_phase_b_forward",
    "replan_phase_b_forward",
]

_NO_LIFTOFF = 30.0  # residual of a prediction without a lift-off
_SAMPLES = 80  # penalty samples along a predicted stance
_HORIZON = 2.5  # longest predicted stance [s]
_THETA2_ROW = np.array([0.0, 0.0, 0.0, 1.0])


@lru_cache(maxsize=8)
def _binomials(n: int) -> np.ndarray:
    return np.array([comb(n - 1, i) for i in range(n)])


def _bernstein(coefficients: np.ndarray, s: float) -> float:
    """sum_i p_i B_i(s) of degree n - 1, s clipped to [0, 1]."""
    s = min(max(s, 0.0), 1.0)
    n = coefficients.size
    k = np.arange(n)
    basis = _binomials(n) * s**k * (1.0 - s) ** (n - 1 - k)
    return float(coefficients @ basis)


class _PinnedStance:
    """:class:`pinhop.contact.PinnedStance` on y = (theta1, theta2, theta1dot, theta2dot)."""

    def __init__(self, robot: Acrobot) -> None:
        self.kernel = PinnedStance(robot)
        self.q, self.v = np.zeros(4), np.zeros(4)

    def evaluate(self, y: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
        """(thetaddot (2,), lam (2,)) under elbow torque tau."""
        self.q[2:], self.v[2:] = y[:2], y[2:]
        dd1, dd2, lam_x, lam_z = self.kernel.solve(self.q, self.v, tau)
        return np.array([dd1, dd2]), np.array([lam_x, lam_z])

    def rhs(self, y: np.ndarray, tau: float) -> np.ndarray:
        return np.concatenate([y[2:], self.evaluate(y, tau)[0]])


@dataclass(frozen=True)
class PhaseBSettings:
    """The bounds and targets of the shooting problem (see :func:`plan_phase_b_forward`).

    Attributes:
        lambda_min: lam_z bound of phase B [N].
        mu: friction coefficient of phase B [-].
        margin: share kept off lam_min, the cone and the torque limit [-].
        clearance: elbow and tip height kept above the ground [m].
        tail: duration of the lift-off stance after x_pl [s].
        min_duration: shortest phase B [s].
        rtol: integration tolerance of the search [-].
        touchdown_momentum: momentum about the foot the touchdown must bring, or None.
        impulse_mu: friction cone the touchdown impulse must lie in, or None.
    """

    lambda_min: float
    mu: float = 1.0
    margin: float = 0.1
    clearance: float = 0.02
    tail: float = 0.1
    min_duration: float = 0.1
    rtol: float = 1e-8
    touchdown_momentum: float | None = None
    impulse_mu: float | None = None


@dataclass(frozen=True)
class ForwardPhaseBPlan:
    """The planned stance from x_eq to the lift-off.

    Attributes:
        theta_eq: equilibrium posture (theta1, theta2) [rad].
        duration: T of the torque polynomial [s].
        coefficients: p_0 .. p_{n-1} [N m].
        t_pl: end of phase B, time of x_pl from the start [s].
        t_lo: predicted lift-off time from the start [s].
        times: sample times of the predicted stance [s].
        states: (theta, thetadot) at ``times`` (k, 4).
        rates: their time derivatives (k, 4).
        forces: contact force (lam_x, lam_z) at ``times`` (k, 2) [N].
        direction_error: predicted lift-off direction - phi_d [rad].
        momentum_error: predicted (L - L_d) / L_d [-].
        touchdown_momentum_error: predicted momentum about the foot at the touchdown minus
            the target (empty without a target) [kg m^2/s].
        lambda_margin: smallest lam_z - lam_min in phase B [N].
        friction_ratio: largest |lam_x| / lam_z in phase B [-].
        peak_torque: largest |tau| of the stance [N m].
        settings: the problem's bounds and targets (a re-plan uses the same).
        iterations: least-squares iterations of the converged start.
        evaluations: predicted stances in total.
        planning_time: wall-clock time [s].
    """

    theta_eq: np.ndarray
    duration: float
    coefficients: np.ndarray
    t_pl: float
    t_lo: float
    times: np.ndarray
    states: np.ndarray
    rates: np.ndarray
    forces: np.ndarray
    direction_error: float
    momentum_error: float
    touchdown_momentum_error: np.ndarray
    lambda_margin: float
    friction_ratio: float
    peak_torque: float
    settings: PhaseBSettings
    iterations: int
    evaluations: int
    planning_time: float

    @property
    def lambda_min(self) -> float:
        """lam_z bound of phase B [N]."""
        return self.settings.lambda_min

    @property
    def mu(self) -> float:
        """Friction coefficient of phase B [-]."""
        return self.settings.mu

    @property
    def q_eq(self) -> np.ndarray:
        """x_eq's configuration, foot at the origin."""
        return np.array([0.0, 0.0, *self.theta_eq])

    def torque(self, t: float) -> float:
        """Planned elbow torque at time t from the start [N m]."""
        return _bernstein(self.coefficients, t / self.duration)

    def state(self, t: float) -> np.ndarray:
        """Planned (theta, thetadot) at time t from the start, cubic Hermite (4,)."""
        return self._spline(min(max(t, 0.0), self.t_lo))

    @cached_property
    def _spline(self) -> CubicHermiteSpline:
        """Hermite interpolant of the predicted stance, built once."""
        return CubicHermiteSpline(self.times, self.states, self.rates, axis=0)

    def x_pl(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at the end of phase B, foot at the origin."""
        y = self.state(self.t_pl)
        return np.array([0.0, 0.0, y[0], y[1]]), np.array([0.0, 0.0, y[2], y[3]])


class _Problem:
    """Residuals of the shooting problem (module docstring)."""

    def __init__(
        self,
        robot: Acrobot,
        theta_eq: np.ndarray,
        phi_d: float,
        planner: FlightPlanner,
        settings: PhaseBSettings,
        start: np.ndarray | None = None,
    ) -> None:
        self.robot, self.phi_d, self.planner, self.settings = robot, phi_d, planner, settings
        margin = settings.margin
        impulse_mu = settings.impulse_mu
        self.impulse_bound = math.inf if impulse_mu is None else (1.0 - margin) * impulse_mu
        self.touchdown_momentum = settings.touchdown_momentum
        self.stance = _PinnedStance(robot)
        self.theta_eq = np.asarray(theta_eq, dtype=float)
        rest = np.array([theta_eq[0], theta_eq[1], 0.0, 0.0])
        self.y0 = rest if start is None else np.asarray(start, dtype=float)
        q_eq = np.array([0.0, 0.0, *theta_eq])
        self.p0 = float(pin.computeGeneralizedGravity(robot.model, robot.data, q_eq)[3])
        self.lambda_min = settings.lambda_min
        self.lambda_bound = (1.0 + margin) * settings.lambda_min
        self.mu_bound = (1.0 - margin) * settings.mu
        self.torque_bound = (1.0 - margin) * robot.torque_limit
        self.clearance, self.tail = settings.clearance, settings.tail
        self.min_duration, self.rtol = settings.min_duration, settings.rtol
        self.evaluations = 0

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        return np.concatenate([[self.p0], x[1:]])

    def predict(self, x: np.ndarray, rtol: float | None = None):
        """Integrate the stance under the torque of x until lam_z = 0 or a link meets the ground."""
        self.evaluations += 1
        duration, p = float(x[0]), self.coefficients(x)

        def tau(t: float) -> float:
            return _bernstein(p, t / duration)

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            return self.stance.rhs(y, tau(t))

        def normal_force(t: float, y: np.ndarray) -> float:
            return float(self.stance.evaluate(y, tau(t))[1][1])

        def ground(t: float, y: np.ndarray) -> float:
            return float(self.robot.points(np.array([0.0, 0.0, y[0], y[1]]))[1:, 1].min())

        for event in (normal_force, ground):
            event.terminal, event.direction = True, -1.0
        tol = self.rtol if rtol is None else rtol
        return solve_ivp(
            rhs,
            (0.0, _HORIZON),
            self.y0,
            method="DOP853",
            rtol=tol,
            atol=tol,
            max_step=0.01,
            events=(normal_force, ground),
            dense_output=True,
        ), tau

    def residuals(self, x: np.ndarray) -> np.ndarray:
        sol, tau = self.predict(x)
        lifted = sol.status == 1 and sol.t_events[0].size > 0
        t_lo = float(sol.t[-1])
        hinges = []
        for t in np.linspace(0.0, t_lo, _SAMPLES):
            y = sol.sol(t)
            torque = tau(t)
            lam = self.stance.evaluate(y, torque)[1]
            height = float(self.robot.points(np.array([0.0, 0.0, y[0], y[1]]))[1:, 1].min())
            hinges += [max(abs(torque) - self.torque_bound, 0.0) / 5.0]
            hinges += [max(self.clearance - height, 0.0) / 0.005]
            in_phase_b = t <= t_lo - self.tail
            hinges += [max(self.lambda_bound - lam[1], 0.0) if in_phase_b else 0.0]
            hinges += [max(abs(lam[0]) - self.mu_bound * lam[1], 0.0) if in_phase_b else 0.0]
        hinges.append(max(self.min_duration + self.tail - t_lo, 0.0) / 0.01)
        errors = self.liftoff_errors(sol.y_events[0][0]) if lifted else None
        if errors is None:
            return np.concatenate([[_NO_LIFTOFF] * (2 + self.n_touchdown), hinges, np.zeros(4)])
        direction, momentum, touchdown, flight = errors
        scaled = [direction / math.radians(0.1), momentum / 0.004, *(touchdown / 0.01)]
        return np.concatenate([scaled, hinges, flight])

    @property
    def n_touchdown(self) -> int:
        return 0 if self.touchdown_momentum is None else 1

    def touchdown_impulse(self, q: np.ndarray, v: np.ndarray, momentum: float) -> np.ndarray:
        """Impulse (Lambda_x, Lambda_z) [N s] of the touchdown the lift-off (q, v) leads to.

        The pre-impact state is the planned landing: posture theta_td, elbow rate theta2dot_td,
        theta1dot from L = ``momentum`` (eq. (7)), CoM velocity of the ballistic flight at t_f.
        """
        t_f = self.planner.landing_time(q, v)
        landing = self.robot.com_velocity(q, v) + np.array([0.0, -self.robot.g * t_f])
        q_td = np.array([0.0, 0.0, *self.planner.theta_td])
        k1, k2 = self.planner.maps.K(self.planner.theta_td[1])
        rate2 = self.planner.theta2_rate_td
        rates = np.array([(momentum - k2 * rate2) / k1, rate2])
        v_td = np.concatenate([landing - self.robot.com_jacobian(q_td)[:, 2:] @ rates, rates])
        return touchdown_impact(self.robot, q_td, v_td).impulse

    def liftoff_errors(self, y: np.ndarray) -> tuple[float, float, np.ndarray, np.ndarray]:
        """(direction error [rad], (L - L_d) / L_d, touchdown momentum error [kg m^2/s],
        hinges of the nominal flight path: torque, elbow/tip and foot clearance, and of the
        touchdown impulse's friction cone)."""
        q = np.array([0.0, 0.0, y[0], y[1]])
        v = np.array([0.0, 0.0, y[2], y[3]])
        velocity = self.robot.com_velocity(q, v)
        direction = math.atan2(velocity[1], velocity[0]) - self.phi_d
        touchdown = np.zeros(self.n_touchdown)
        try:
            desired = exact_momentum(self.robot, q, v, self.planner.theta_td, self.planner)
            peak, body, foot = self.planner.nominal_margins(q, v)
            impulse = (
                self.touchdown_impulse(q, v, desired) if self.impulse_bound < math.inf else (0, 1)
            )
            flight = np.array(
                [
                    max(peak - 0.9 * self.planner.torque_bound, 0.0) / 5.0,
                    max(self.clearance - body, 0.0) / 0.005,
                    max(-foot, 0.0) / 0.001,  # the foot leaves the ground at 0
                    max(abs(impulse[0]) - self.impulse_bound * impulse[1], 0.0) / 0.01,
                ]
            )
            if self.touchdown_momentum is not None:
                t_f = self.planner.landing_time(q, v)
                landing = velocity + np.array([0.0, -self.robot.g * t_f])
                offset = self.robot.com(np.array([0.0, 0.0, *self.planner.theta_td]))
                moment = self.robot.total_mass * (offset[0] * landing[1] - offset[1] * landing[0])
                touchdown = np.array([desired + moment - self.touchdown_momentum])
        except NoTouchdownError:  # no touchdown in theta_td: flat, large
            return direction, 3.0, touchdown + 3.0, np.full(4, 3.0)
        momentum = (self.robot.angular_momentum(q, v) - desired) / desired
        return direction, momentum, touchdown, flight


def plan_phase_b_forward(
    robot: Acrobot,
    theta2_eq: float,
    phi_d: float,
    planner: FlightPlanner,
    lambda_min: float,
    mu: float = 1.0,
    terms: int = 9,
    margin: float = 0.1,
    clearance: float = 0.02,
    tail: float = 0.1,
    min_duration: float = 0.1,
    starts: int = 12,
    seed: int = 3,
    max_nfev: int = 60,
    goal: float = 1e-6,
    rtol: float = 1e-8,
    touchdown_momentum: float | None = None,
    impulse_mu: float | None = None,
) -> ForwardPhaseBPlan:
    """Plan phase B and the lift-off stance from x_eq (module docstring).

    Args:
        robot: the acrobot.
        theta2_eq: elbow angle of x_eq [rad]; theta1_eq puts the CoM above the foot.
        phi_d: lift-off direction [rad].
        planner: the flight planner whose path defines L_d (its theta_td is the landing).
        lambda_min: lam_z bound of phase B [N].
        mu: friction coefficient of phase B [-].
        terms: number n of torque coefficients (p_0 fixed).
        margin: the plan keeps lam_z >= (1 + margin) lam_min, |lam_x| <= (1 - margin) mu lam_z
            and |tau| <= (1 - margin) tau_max [-].
        clearance: elbow and tip height kept above the ground [m].
        tail: duration of the lift-off stance after x_pl [s].
        min_duration: shortest phase B [s].
        starts: random starts tried in turn until one converges.
        seed: seed of the starts' generator.
        max_nfev: residual evaluations of one start.
        goal: the residual's squared norm below which a start counts as converged.
        rtol: integration tolerance of the search (the final plan uses 1e-10).
        touchdown_momentum: if given, the angular momentum about the foot at the touchdown
            the lift-off leads to (L_d plus the ballistic CoM's moment at the landing time in
            theta_td; the impact conserves it) must equal it [kg m^2/s]: phase A can only
            vault from some touchdowns, so the gait asks for the one it was planned for.
        impulse_mu: if given, the predicted touchdown impulse must lie in the cone
            (1 - margin) impulse_mu (a touchdown without slip at that friction) [-].

    Raises:
        PlanningError: bad settings, or no start converged (the message gives the best cost).
    """
    started = time.perf_counter()
    if not (isinstance(terms, int) and terms >= 3):
        raise PlanningError(f"{terms=}, expected an integer >= 3")
    for name, value in (("tail", tail), ("min_duration", min_duration), ("mu", mu)):
        if not (value > 0.0):
            raise PlanningError(f"{name}={value!r}, expected a value > 0")
    if not (math.isfinite(lambda_min) and lambda_min >= 0.0):
        raise PlanningError(f"{lambda_min=}, expected a finite bound >= 0 [N]")
    theta_eq = np.array([equilibrium_theta1(robot, theta2_eq), float(theta2_eq)])
    settings = PhaseBSettings(
        float(lambda_min),
        float(mu),
        margin,
        clearance,
        tail,
        min_duration,
        rtol,
        None if touchdown_momentum is None else float(touchdown_momentum),
        impulse_mu,
    )
    problem = _Problem(robot, theta_eq, phi_d, planner, settings)
    lower, upper = _bounds(robot, terms)
    rng = np.random.default_rng(seed)
    best = None
    for _ in range(starts):
        x0 = np.concatenate([[rng.uniform(0.2, 0.8)], problem.p0 + rng.uniform(-60, 60, terms - 1)])
        x0 = np.clip(x0, lower, upper)
        result = least_squares(
            problem.residuals, x0, diff_step=1e-4, max_nfev=max_nfev, bounds=(lower, upper)
        )
        cost = float(result.fun @ result.fun)
        if best is None or cost < best[0]:
            best = (cost, result)
        if cost < goal:
            break
    if best is None or best[0] >= goal:
        raise PlanningError(
            f"phase B (forward) did not converge from x_eq theta = {np.degrees(theta_eq)} deg: "
            f"best cost {best[0]:.3e} >= {goal:g} after {starts} starts"
        )
    return _verified(problem, best[1], started)


def _bounds(robot: Acrobot, terms: int) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the variables (T [s], p_1 .. p_{n-1} [N m])."""
    limit = robot.torque_limit
    return np.array([0.05] + [-limit] * (terms - 1)), np.array([2.0] + [limit] * (terms - 1))


def replan_phase_b_forward(
    robot: Acrobot,
    plan: ForwardPhaseBPlan,
    q: np.ndarray,
    v: np.ndarray,
    phi_d: float,
    planner: FlightPlanner,
    max_nfev: int = 40,
    goal: float = 1e-6,
) -> ForwardPhaseBPlan:
    """Re-plan phase B from the actual start (q, v) near x_eq, warm started from ``plan``.

    Same problem as :func:`plan_phase_b_forward` (the plan's settings) from the state
    (theta, thetadot) of (q, v) instead of rest at x_eq; p_0 stays the plan's.

    Raises:
        PlanningError: the least squares did not reach ``goal`` (the message gives the cost).
    """
    started = time.perf_counter()
    start = np.array([q[2], q[3], v[2], v[3]], dtype=float)
    if not np.all(np.isfinite(start)):
        raise PlanningError(f"phase B re-plan from a non-finite state q={q}, v={v}")
    problem = _Problem(robot, plan.theta_eq, phi_d, planner, plan.settings, start=start)
    lower, upper = _bounds(robot, plan.coefficients.size)
    x0 = np.clip(np.concatenate([[plan.duration], plan.coefficients[1:]]), lower, upper)
    result = least_squares(
        problem.residuals, x0, diff_step=1e-4, max_nfev=max_nfev, bounds=(lower, upper)
    )
    cost = float(result.fun @ result.fun)
    if cost >= goal:
        raise PlanningError(
            f"phase B re-plan from theta = {np.degrees(start[:2])} deg, thetadot = {start[2:]} "
            f"rad/s did not converge: cost {cost:.3e} >= {goal:g}"
        )
    return _verified(problem, result, started)


def _verified(problem: _Problem, result, started: float) -> ForwardPhaseBPlan:
    """Re-integrate the converged torque at 1e-10 and measure the plan's margins."""
    x = result.x
    sol, tau = problem.predict(x, rtol=1e-10)
    if not (sol.status == 1 and sol.t_events[0].size):
        raise PlanningError("phase B (forward): the verified stance does not lift off")
    t_lo = float(sol.t_events[0][0])
    t_pl = t_lo - problem.tail
    times = np.unique(np.concatenate([np.arange(0.0, t_lo, 1e-3), [t_pl, t_lo]]))
    states = np.array([sol.sol(t) for t in times])
    rates = np.array([problem.stance.rhs(y, tau(t)) for t, y in zip(times, states, strict=True)])
    forces = np.array(
        [problem.stance.evaluate(y, tau(t))[1] for t, y in zip(times, states, strict=True)]
    )
    phase_b = times <= t_pl
    direction, momentum, touchdown, _ = problem.liftoff_errors(sol.y_events[0][0])
    return ForwardPhaseBPlan(
        theta_eq=problem.theta_eq.copy(),
        duration=float(x[0]),
        coefficients=problem.coefficients(x),
        t_pl=t_pl,
        t_lo=t_lo,
        times=times,
        states=states,
        rates=rates,
        forces=forces,
        direction_error=direction,
        momentum_error=momentum,
        touchdown_momentum_error=touchdown,
        lambda_margin=float(forces[phase_b, 1].min() - problem.lambda_min),
        friction_ratio=float(np.max(np.abs(forces[phase_b, 0]) / forces[phase_b, 1])),
        peak_torque=float(max(abs(tau(t)) for t in times)),
        settings=problem.settings,
        iterations=int(result.njev or 0),
        evaluations=problem.evaluations,
        planning_time=time.perf_counter() - started,
    )


def _lqr_gains(
    stance: _PinnedStance,
    plan: ForwardPhaseBPlan,
    step: float,
    weights: np.ndarray,
    torque_weight: float,
) -> np.ndarray:
    """Finite-horizon discrete LQR gains K_k on the plan's grid t_k = k step (k, 4)."""
    grid = np.arange(0.0, plan.t_lo + step, step)
    eps = 1e-6
    gains = np.zeros((grid.size, 4))
    cost = np.diag(weights)
    value = cost.copy()
    for k in range(grid.size - 1, -1, -1):
        y, tau = plan.state(grid[k]), plan.torque(grid[k])
        f0 = stance.rhs(y, tau)
        a = np.empty((4, 4))
        for j in range(4):
            dy = np.zeros(4)
            dy[j] = eps
            a[:, j] = (stance.rhs(y + dy, tau) - stance.rhs(y - dy, tau)) / (2 * eps)
        b = (stance.rhs(y, tau + eps) - f0) / eps
        ad = np.eye(4) + a * step + 0.5 * (a @ a) * step**2
        bd = b * step
        gain = (bd @ value @ ad) / (torque_weight + bd @ value @ bd)
        gains[k] = gain
        value = cost * step + ad.T @ value @ (ad - np.outer(bd, gain))
        value = 0.5 * (value + value.T)
    return gains


class ForwardPhaseBController:
    """Tracks a :class:`ForwardPhaseBPlan` from x_eq to the lift-off (module docstring).

    tau = tau_plan(t) - K(t) (x - x_plan(t)), through the stance QP up to t_pl (phase B), then
    clipped to the torque limit in the lift-off stance. In flight it hands over to ``then``.
    With a ``planner``, a first stance state farther than ``replan_threshold`` from the plan's
    start re-plans the stance from it (:func:`replan_phase_b_forward`, a few seconds): the
    short hop's flight can correct only about a tenth of a degree of touchdown posture, more
    than the LQR leaves from a start 0.01 deg off. A failed re-plan keeps the plan
    (``replan_error``).

    Args:
        robot: the controller's model.
        plan: the plan.
        t_start: time at which the plan starts (x_eq) [s].
        then: the flight controller after the lift-off (``torque(t, q, v, "flight")``).
        friction_margin: the QP's cone is friction_margin * mu [-].
        step: grid of the LQR gains [s].
        weights: state weights of the LQR (theta [1/rad^2], thetadot [s^2/rad^2]).
        torque_weight: torque weight of the LQR [1/(N m)^2].
        phi_d: lift-off direction of the re-plan [rad] (with ``planner``).
        planner: the flight planner of the re-plan; None: never re-plan.
        replan_threshold: largest |x - x_plan(0)| tracked without a re-plan [rad, rad/s].
    """

    def __init__(
        self,
        robot: Acrobot,
        plan: ForwardPhaseBPlan,
        t_start: float,
        then=None,
        friction_margin: float = 0.95,
        step: float = 2e-3,
        weights: tuple[float, float, float, float] = (1e4, 1e4, 1e2, 1e2),
        torque_weight: float = 1e-2,
        phi_d: float | None = None,
        planner: FlightPlanner | None = None,
        replan_threshold: float = 1e-4,
    ) -> None:
        self.robot, self.t_start, self.then = robot, float(t_start), then
        self.step = step
        self._lqr = (np.asarray(weights, float), torque_weight)
        self.phi_d, self.planner, self.replan_threshold = phi_d, planner, replan_threshold
        self.replan_error: str | None = None
        self.replanned = False
        self._started = False
        self._use(plan)
        self.qp = StanceQP(robot, lambda_min=plan.lambda_min, mu=friction_margin * plan.mu)
        self.kernel = PinnedStance(robot)
        self.active_log: list[tuple[float, tuple[str, ...]]] = []

    def _use(self, plan: ForwardPhaseBPlan) -> None:
        self.plan = plan
        self.gains = _lqr_gains(_PinnedStance(self.robot), plan, self.step, *self._lqr)

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Re-plan from the first stance state if it is off the plan's start."""
        self._started = True
        deviation = np.array([q[2], q[3], v[2], v[3]]) - self.plan.state(0.0)
        if self.planner is None or np.abs(deviation).max() <= self.replan_threshold:
            return
        try:
            self._use(replan_phase_b_forward(self.robot, self.plan, q, v, self.phi_d, self.planner))
            self.replanned = True
        except PlanningError as exc:
            self.replan_error = str(exc)

    @property
    def t_pl(self) -> float:
        """Absolute time of x_pl, the end of phase B [s]."""
        return self.t_start + self.plan.t_pl

    def desired_torque(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """Planned torque plus the LQR correction, before the QP [N m]."""
        elapsed = t - self.t_start
        k = min(max(round(elapsed / self.step), 0), self.gains.shape[0] - 1)
        error = np.array([q[2], q[3], v[2], v[3]]) - self.plan.state(elapsed)
        return self.plan.torque(elapsed) - float(self.gains[k] @ error)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m]."""
        if phase == "flight":
            if self.then is None:
                raise ControllerError("phase B (forward) has no flight controller to hand over to")
            return self.then.torque(t, q, v, phase)
        if not self._started:
            self.start(q, v)
        tau = self.desired_torque(t, q, v)
        limit = self.robot.torque_limit
        if t >= self.t_pl:
            return min(max(tau, -limit), limit)
        _, a0_2, _, b_2, *_ = self.kernel.affine(q, v)
        desired = a0_2 + b_2 * tau
        solution = self.qp.solve(q, v, _THETA2_ROW, 0.0, desired)
        if solution.active:
            self.active_log.append((t, solution.active))
        return solution.tau

    def on_event(self, event) -> None:
        hook = getattr(self.then, "on_event", None)
        if callable(hook):
            hook(event)
