"""Closed-loop lift-off control of the stance phase (paper section 3.3) and the hand-over.

With d fixed and xi = 0 the torque no longer acts on the zero dynamics (12): their state is
fixed by the conserved quantity E, so a perturbed start lifts off elsewhere, with the wrong
direction and L (fixed-d baseline, ``replan=False``: stabilised output zeroing with d = d_C).
The paper's output regulation / backstepping gives no design; :class:`LiftoffController`
re-plans the stance from the actual start state instead and then tracks the plan:

    tau = c_lo(x; d) + sum_i p_i B_i(s) - (k1 e + k2 edot) / L_g L_f h_lo,   s = (t - t0) / T,

with c_lo the output-zeroing input (11) of h_lo(theta, d) (hddot = 0: the CoM keeps its
elevation rate seen from P), B_i the Bernstein polynomials of degree n - 1 on s in [0, 1]
(after s = 1 the last value p_{n-1} fades out over ``ramp`` = 2 ms with a C2 smoothstep), and
e = h_lo - h_planned(t) the output's deviation from the predicted stance (zero on the model; it
corrects integration and model drift). The free parameters (d, p_0..p_{n-1}) are found by
shooting on the model (:func:`shape_liftoff`): the stance is predicted up to lam_z = 0 and a
least-squares (``scipy.optimize.least_squares``, trust region) drives the two lift-off
conditions that matter to zero,

    direction atan2(zdot_com, xdot_com) = phi_d   and   L = L_d(x_lo),

with L_d exact for the flight planner's nominal path from the *predicted* lift-off state (the
lift-off time is free), a penalty on torques beyond ``torque_margin`` of the limit, and a small
regularisation towards the nominal (d_C, p = 0).

Why not the paper's structure (re-plan d only, keep the CoM on a line): measured on the default
robot, 1-D shooting on d with the output error blended away meets the acceptance in 6 of 20
perturbed starts. The decoupling |L_g L_f h_lo| is only 0.05..0.4 rad/s^2 per N m: forcing the
output back to 0 in 0.05 s costs about 30 N m per 5 mm of d and triggers early lift-offs (lam_z
moves 0.6..1.4 N per N m), so the miss is a discontinuous function of d. With h_lo left free
(hddot = 0) a torque shaping spends the torque where it is cheap; but every smooth shaping that
ends before the lift-off moves (direction, L) along one line only (measured: the Jacobian rows
are parallel to 1e-2, the direction is locked by the start's h and hdot). Two mechanisms give
the second dimension: an early torque (when |L_g L_f h_lo| is largest) with a longer stance,
and the fade of p_{n-1} after T, which pulls lam_z to 0 while the torque is still off c_lo: the
plan chooses the lift-off state, the simulation finds the lift-off by lam_z = 0 during the
fade (not by a timer: lam_z reaches 0 continuously). Re-planning is done once, at the start
(there is no earlier phase to correct from); the plan is exact on the model, so the simulated
lift-off is the predicted one. Predictions with lam_z <= 0 before the lift-off are rejected
(the normal-force event only sees lam_z falling through 0).

Measured (default robot, 80 N m elbow, nominal plan, the 20 seeded starts of the test, angles
+-2 deg, rates +-0.1 rad/s): 19 of 20 clean lift-offs within 0.5 deg and 2 % (18 of them within
0.05 deg and 0.2 %), peak torque <= 77 N m, stances of 0.10..0.19 s; the fixed-d baseline meets
0 of 20 (L errors -64 %..+143 %, most with a saturated torque). The one miss (-2.0 deg) needs an
early negative torque that would pull the foot off the ground (lam_z at the start is ~40 N and
falls ~1.4 N per N m): the contact, not the search, limits it. A re-plan costs 0.4..16 s of
Python (50..1300 predicted stances of ~20 ms); a stance tick ~35 us (benchmarks/liftoff.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares
from scipy.special import comb

from pinhop.errors import ControllerError, SingularityError
from pinhop.paper.flight.maps import NoTouchdownError
from pinhop.paper.flight.planner import FlightPlanner, exact_momentum
from pinhop.paper.liftoff.plan import LiftoffPlan
from pinhop.paper.liftoff.stance import StanceTerms, stance_terms
from pinhop.robot.model import Acrobot
from pinhop.sim.events import TerminalEvent

__all__ = [
    "LiftoffShaping",
    "PredictedLiftoff",
    "PredictionOptions",
    "ShapedLiftoffLaw",
    "ShapingSettings",
    "predict_liftoff",
    "shape_liftoff",
]


_NO_LIFTOFF = 30.0  # residual of a prediction that ends without a lift-off
_SAMPLES = 40  # torque samples of a prediction (the torque penalty)
_FD_STEP = 1e-3  # relative finite-difference step of the least-squares Jacobian


class _GoalMetError(Exception):
    """Raised by the shaping residual at parameters whose lift-off meets the goal."""

    def __init__(self, x: np.ndarray) -> None:
        super().__init__("lift-off goal met")
        self.x = np.array(x, dtype=float)


class ShapedLiftoffLaw:
    """The stance torque c_lo(x; d) + sum_i p_i B_i(s) - (k1 e + k2 edot) / L_g L_f h_lo.

    B_i(s) = C(n-1, i) s^i (1 - s)^(n-1-i), i = 0..n-1, s = (t - t0) / duration; after s = 1
    the last value p_{n-1} fades out over ``ramp`` with the smoothstep 10u^3 - 15u^4 + 6u^5
    (the torque stays continuous). e = h_lo - h_ref(t) with h_ref the predicted output;
    without a reference (prediction) e = 0.

    Args:
        robot: the acrobot.
        d: ground point offset of h_lo [m].
        phi_d: line elevation [rad].
        coefficients: p_0..p_{n-1} [N m].
        t0: start of the shaping [s].
        duration: shaping time T > 0 [s].
        gains: (k1, k2) of the output tracking [1/s^2, 1/s].
        ramp: fade-out time of the last shaping value after T [s].
    """

    def __init__(
        self,
        robot: Acrobot,
        d: float,
        phi_d: float,
        coefficients: np.ndarray,
        t0: float,
        duration: float,
        gains: tuple[float, float] = (400.0, 40.0),
        ramp: float = 0.01,
    ) -> None:
        if not (duration > 0.0 and ramp > 0.0):
            raise ControllerError(f"shaping {duration=} and {ramp=}, expected both > 0 [s]")
        self.ramp = float(ramp)
        self.robot, self.d, self.phi_d = robot, float(d), float(phi_d)
        self.coefficients = np.asarray(coefficients, dtype=float)
        self.t0, self.duration, self.gains = float(t0), float(duration), gains
        n = self.coefficients.size
        self._binomials = np.array([comb(n - 1, i) for i in range(n)])
        self._powers = np.arange(n)
        self.data = robot.model.createData()
        self.reference: Callable[[float], tuple[float, float]] | None = None

    def shaping(self, t: float) -> float:
        """sum_i p_i B_i(s) for s <= 1, then p_{n-1} faded out over ``ramp`` [N m]."""
        if self.coefficients.size == 0:
            return 0.0
        s = (t - self.t0) / self.duration
        if s > 1.0:
            u = (t - self.t0 - self.duration) / self.ramp
            if u >= 1.0:
                return 0.0
            return float(self.coefficients[-1]) * (1.0 - u**3 * (10.0 - 15.0 * u + 6.0 * u * u))
        s = max(s, 0.0)
        n = self.coefficients.size
        basis = self._binomials * s**self._powers * (1.0 - s) ** (n - 1 - self._powers)
        return float(self.coefficients @ basis)

    def terms(self, q: np.ndarray, v: np.ndarray) -> StanceTerms:
        """:func:`stance_terms` of this law's h_lo."""
        return stance_terms(self.robot, self.data, q, v, self.d, self.phi_d)

    def torque_from(self, t: float, terms: StanceTerms) -> float:
        """The (unclipped) torque [N m] at time t given the stance terms at the state."""
        tau = terms.zeroing + self.shaping(t)
        if self.reference is not None:
            h_ref, h_dot_ref = self.reference(t)
            k1, k2 = self.gains
            tau -= (k1 * (terms.h - h_ref) + k2 * (terms.h_dot - h_dot_ref)) / terms.decoupling
        return tau

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """The (unclipped) stance torque [N m]."""
        return self.torque_from(t, self.terms(q, v))


@dataclass(frozen=True)
class PredictedLiftoff:
    """The end of a predicted stance.

    Attributes:
        t: lift-off time [s] (end of the prediction if there is none).
        q: configuration at the end.
        v: velocity at the end.
        reason: "liftoff", "ground" (elbow or tip touched), "singular", "horizon", or "pull"
            (lam_z <= 0 at a sample before the lift-off, e.g. from the start: the normal-force
            event only sees lam_z falling through 0).
        peak_torque: largest |tau| requested on the way (before clipping) [N m].
        torques: requested torques at ``samples`` instants from the start to the end [N m].
        output: dense (h_lo, hdot_lo) of the predicted stance, a function of time.
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    reason: str
    peak_torque: float
    torques: np.ndarray
    output: Callable[[float], tuple[float, float]] | None = None


def predict_liftoff(
    robot: Acrobot,
    law: ShapedLiftoffLaw,
    q0: np.ndarray,
    v0: np.ndarray,
    t0: float,
    horizon: float,
    samples: int = _SAMPLES,
    min_decoupling: float = 1e-3,
    tolerance: float = 1e-9,
    max_step: float = 0.005,
) -> PredictedLiftoff:
    """Predict the stance under ``law`` (torque clipped to the limit) up to lam_z = 0.

    Args:
        robot: the controller's model.
        law: the stance torque law (its reference, if any, is ignored: e = 0 by construction).
        q0: start configuration (4,), foot on the ground.
        v0: start velocity (4,), foot at rest.
        t0: start time [s].
        horizon: longest stance to predict [s].
        samples: torque samples returned (peak and torque penalty).
        min_decoupling: the prediction stops ("singular") where |L_g L_f h_lo| falls below it.
        tolerance: rtol and atol of DOP853.
        max_step: largest integration step [s].
    """
    limit = robot.torque_limit
    reference, law.reference = law.reference, None
    cache: dict[str, tuple] = {}

    def evaluate(t: float, y: np.ndarray) -> tuple[np.ndarray, float, float]:
        """(thetaddot, lam_z, requested torque) at (t, y), cached for the event functions."""
        key = (t, y.tobytes())
        if cache.get("key") == key:
            return cache["value"]
        terms = law.terms(y[:4], y[4:])
        if abs(terms.decoupling) < min_decoupling:
            raise SingularityError(
                f"predicted stance reaches |L_g L_f h_lo| = {abs(terms.decoupling):.2e} < "
                f"{min_decoupling} at t={t:.6f} s, q={y[:4]}"
            )
        tau = law.torque_from(t, terms)
        applied = min(max(tau, -limit), limit)
        accel = np.array(
            [0.0, 0.0, terms.a0[0] + terms.b[0] * applied, terms.a0[1] + terms.b[1] * applied]
        )
        value = (accel, terms.lam0[1] + terms.lam_b[1] * applied, tau)
        cache["key"], cache["value"] = key, value
        return value

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[4:], evaluate(t, y)[0]])

    def normal_force(t: float, y: np.ndarray) -> float:
        return evaluate(t, y)[1]

    def ground(t: float, y: np.ndarray) -> float:
        return float(robot.points(y[:4])[1:, 1].min())

    y0 = np.concatenate([np.asarray(q0, float), np.asarray(v0, float)])
    y0[4:6] = 0.0
    try:
        sol = solve_ivp(
            rhs,
            (t0, t0 + horizon),
            y0,
            method="DOP853",
            rtol=tolerance,
            atol=tolerance,
            max_step=max_step,
            events=(TerminalEvent(normal_force, -1.0), TerminalEvent(ground, -1.0)),
            dense_output=True,
        )
        reason, t_end, y_end = "horizon", float(sol.t[-1]), sol.y[:, -1]
        for kind, times, states in zip(
            ("liftoff", "ground"), sol.t_events, sol.y_events, strict=True
        ):
            if times.size and times[0] <= t_end:
                reason, t_end, y_end = kind, float(times[0]), states[0]
        times = np.linspace(t0, t_end, samples)
        rows = [evaluate(t, sol.sol(t)) for t in times]
        torques = np.array([row[2] for row in rows])
        if reason == "liftoff" and min(row[1] for row in rows[:-1]) <= 0.0:
            reason = "pull"  # lam_z <= 0 before the lift-off: the ground would have to pull
    except SingularityError:
        law.reference = reference
        return PredictedLiftoff(math.nan, y0[:4], y0[4:], "singular", math.inf, np.array([]))
    finally:
        law.reference = reference
    steps = [abs(evaluate(t, y)[2]) for t, y in zip(sol.t, sol.y.T, strict=True)]
    peak = max(float(np.abs(torques).max()), max(steps))
    dense = sol.sol
    terms_data = robot.model.createData()

    def output(t: float) -> tuple[float, float]:
        y = dense(min(max(t, t0), t_end))
        terms = stance_terms(robot, terms_data, y[:4], y[4:], law.d, law.phi_d)
        return terms.h, terms.h_dot

    return PredictedLiftoff(t_end, y_end[:4], y_end[4:], reason, peak, torques, output)


class PredictionOptions(TypedDict, total=False):
    """Keyword arguments of :func:`predict_liftoff` (its defaults where left out)."""

    samples: int
    min_decoupling: float
    tolerance: float
    max_step: float


@dataclass(frozen=True)
class ShapingSettings:
    """Settings of :func:`shape_liftoff`.

    Attributes:
        terms: number n of Bernstein shaping terms p_i [-].
        attempts: (T as a share of the planned stance U_dC, d - d_C [m]) of the initial
            guesses, tried in turn until one meets the goal.
        ramp: time over which the last shaping value fades out after T [s].
        torque_margin: share of the torque limit beyond which requested torques are penalised.
        direction_scale: direction error counted as one unit of the residual [rad].
        momentum_scale: relative L error counted as one unit of the residual [-].
        offset_scale: d - d_C counted as one unit of the regularisation [m].
        torque_scale: p_i counted as one unit of the regularisation [N m].
        regularisation: weight of the regularisation towards (d_C, 0) [-].
        goal: both lift-off errors below this many residual units end the search [-].
        tolerance: ftol and xtol of the least squares [-].
        max_evaluations: cap on the least-squares iterations' residual evaluations (the
            finite-difference Jacobians come on top).
        prediction: keyword arguments of :func:`predict_liftoff` in the search (the final
            prediction, whose output the controller tracks, uses its defaults).
    """

    terms: int = 6
    attempts: tuple[tuple[float, float], ...] = ((1.2, 0.0), (1.2, -0.02), (1.2, 0.02), (2.0, 0.0))
    ramp: float = 0.002
    torque_margin: float = 0.95
    direction_scale: float = math.radians(0.1)
    momentum_scale: float = 0.004
    offset_scale: float = 0.01
    torque_scale: float = 5.0
    regularisation: float = 0.1
    goal: float = 0.5
    tolerance: float = 1e-4
    max_evaluations: int = 100
    prediction: PredictionOptions = field(
        default_factory=lambda: PredictionOptions(tolerance=1e-8, max_step=0.01)
    )


@dataclass(frozen=True)
class LiftoffShaping:
    """The re-planned stance: the law and its predicted lift-off.

    Attributes:
        law: the stance torque law (d, p, T).
        predicted: the predicted stance end.
        direction_error: predicted atan2(zdot_com, xdot_com) - phi_d at lift-off [rad].
        momentum_error: predicted (L - L_d) / L_d at lift-off [-].
        evaluations: predictions made by the solver.
    """

    law: ShapedLiftoffLaw
    predicted: PredictedLiftoff
    direction_error: float
    momentum_error: float
    evaluations: int


def _search(
    residual_for: Callable[[float], Callable[[np.ndarray], np.ndarray]],
    settings: ShapingSettings,
) -> tuple[np.ndarray, float]:
    """(x, T share) by least squares from each of ``attempts`` in turn until the goal is met.

    A guess whose prediction has no lift-off is skipped (the residual is flat there); where no
    run meets the goal, the parameters with the smallest lift-off errors are returned.
    """
    best, best_miss = (np.zeros(settings.terms + 1), settings.attempts[0][0]), math.inf
    for fraction, offset in settings.attempts:
        residual = residual_for(fraction)
        seed = np.concatenate([[offset / settings.offset_scale], np.zeros(settings.terms)])
        try:
            if residual(seed)[0] == _NO_LIFTOFF:
                continue
            x = least_squares(
                residual,
                seed,
                diff_step=_FD_STEP,
                max_nfev=settings.max_evaluations,
                ftol=settings.tolerance,
                xtol=settings.tolerance,
            ).x
        except _GoalMetError as met:
            return met.x, fraction
        miss = residual(x)
        if float(miss[:2] @ miss[:2]) < best_miss:
            best, best_miss = (x, fraction), float(miss[:2] @ miss[:2])
    return best


def liftoff_errors(
    robot: Acrobot, q: np.ndarray, v: np.ndarray, phi_d: float, planner: FlightPlanner
) -> tuple[float, float]:
    """(direction error [rad], (L - L_d) / L_d [-]) of a lift-off state, L_d exact.

    Raises:
        NoTouchdownError: no touchdown in theta_td exists from this lift-off state.
    """
    velocity = robot.com_velocity(q, v)
    direction = math.atan2(velocity[1], velocity[0]) - phi_d
    desired = exact_momentum(robot, q, v, planner.theta_td, planner)
    return direction, (robot.angular_momentum(q, v) - desired) / desired


def shape_liftoff(
    robot: Acrobot,
    plan: LiftoffPlan,
    planner: FlightPlanner,
    t0: float,
    q0: np.ndarray,
    v0: np.ndarray,
    settings: ShapingSettings | None = None,
    gains: tuple[float, float] = (400.0, 40.0),
) -> LiftoffShaping:
    """Re-plan (d, p) from the start state so that the predicted lift-off meets A and B.

    Trust-region least squares (``scipy.optimize.least_squares``, forward-difference Jacobian)
    on the residual (direction error, relative L error, torque excess, regularisation), each
    scaled by :class:`ShapingSettings`; it stops at the first parameters whose lift-off has both
    errors below ``goal`` residual units with every requested torque inside the limit. Where a
    predicted lift-off has no touchdown in theta_td (L_d undefined) the plan's L_d stands in, so
    that the residual stays continuous; a prediction that ends without a lift-off scores a flat
    penalty, and the search runs from each of ``attempts`` in turn until one meets the goal.

    Args:
        robot: the controller's model.
        plan: the lift-off plan (d_C, phi_d, the planned stance duration).
        planner: the flight planner whose nominal path defines L_d.
        t0: start time [s].
        q0: start configuration (4,).
        v0: start velocity (4,).
        settings: shaping settings.
        gains: (k1, k2) of the law's output tracking.
    """
    settings = ShapingSettings() if settings is None else settings
    phi_d = plan.target.phi_d
    horizon = 3.0 * plan.arc.duration + 0.2
    scale = np.array([settings.offset_scale] + [settings.torque_scale] * settings.terms)
    bound = settings.torque_margin * robot.torque_limit
    count = [0]

    def law_of(x: np.ndarray, fraction: float) -> ShapedLiftoffLaw:
        values = x * scale
        duration = fraction * plan.arc.duration
        return ShapedLiftoffLaw(
            robot, plan.d + values[0], phi_d, values[1:], t0, duration, gains, settings.ramp
        )

    def residual_for(fraction: float) -> Callable[[np.ndarray], np.ndarray]:
        def residual(x: np.ndarray) -> np.ndarray:
            count[0] += 1
            law = law_of(x, fraction)
            end = predict_liftoff(robot, law, q0, v0, t0, horizon, **settings.prediction)
            penalty = settings.regularisation * x
            if end.reason != "liftoff":
                flat = [_NO_LIFTOFF, _NO_LIFTOFF]
                return np.concatenate([flat, np.full(_SAMPLES, 0.0), penalty])
            exact = True
            try:
                direction, momentum = liftoff_errors(robot, end.q, end.v, phi_d, planner)
            except NoTouchdownError:  # L_d undefined there: the plan's L_d stands in
                velocity = robot.com_velocity(end.q, end.v)
                direction = math.atan2(velocity[1], velocity[0]) - phi_d
                momentum = robot.angular_momentum(end.q, end.v) / plan.desired_momentum - 1.0
                exact = False
            errors = [direction / settings.direction_scale, momentum / settings.momentum_scale]
            excess = np.maximum(np.abs(end.torques) - bound, 0.0)
            met = max(abs(errors[0]), abs(errors[1])) < settings.goal
            if exact and met and end.peak_torque < robot.torque_limit:
                raise _GoalMetError(x)
            return np.concatenate([errors, excess, penalty])

        return residual

    x, fraction = _search(residual_for, settings)
    law = law_of(x, fraction)
    predicted = predict_liftoff(robot, law, q0, v0, t0, horizon)
    direction, momentum = math.nan, math.nan
    if predicted.reason == "liftoff":
        try:
            direction, momentum = liftoff_errors(robot, predicted.q, predicted.v, phi_d, planner)
        except NoTouchdownError:
            pass
    law.reference = predicted.output
    return LiftoffShaping(law, predicted, direction, momentum, count[0])
