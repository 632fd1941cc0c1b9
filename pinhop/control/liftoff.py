"""Closed-loop lift-off control of the stance phase (paper section 3.3) and the hand-over.

With d fixed and xi = 0 the torque no longer acts on the zero dynamics (12): their state is
fixed by the conserved quantity E, so a perturbed start lifts off elsewhere on another level
set, with the wrong L. Instead of the paper's output regulation / backstepping (it gives no
design), :class:`LiftoffController` re-plans from the actual state:

1. the output is h = phi(theta, d) - phi_d - r(t), with r a cubic that starts at the actual
   error (h0, hdot0) and vanishes after ``blend_fraction`` of the planned arc, so output zeroing
   (11) keeps h = 0 from the start without a high gain (the decoupling |L_g L_f h_lo| is small,
   about 0.05..0.2 / (s^2 N m), so a high gain would need hundreds of N m);
2. d is chosen by shooting: the stance is predicted on the controller's model up to lam_z = 0
   and d is solved so that L = L_d at that lift-off (scan and bisection on L - L_d(x_lo)), with
   L_d the exact momentum of the flight planner's nominal path from that lift-off state;
   predicted lift-offs before the end of the blend (not on the line yet) do not count.

Measured limits (default robot, 80 N m elbow, nominal plan, 20 seeded starts at +-2 deg,
+-0.1 rad/s, ``examples/liftoff.py --perturbed 20``): re-planning meets 0.5 deg and 2 % in 6 of
20, the fixed-d baseline in 0 of 20. The stance is a 0.1 s swing at up to 57 N m with
|L_g L_f h_lo| of 0.05..0.4, so the lift-off state is very sensitive to the start; where no d
in the window gives L = L_d (the start lifts off early with too much L) the controller keeps
the baseline. A transverse stabilisation of the arc is the natural next step.

A residual stabilising term -k1 h - k2 hdot corrects model/integration drift. The fixed-d
baseline (``replan=False``) is plain stabilised output zeroing with d = d_C.

Hand-over: the lift-off is clean only if the first flight torque makes the foot rise (DESIGN.md,
Findings). In flight the controller tracks the flight planner's nominal theta2 path, planned at
the lift-off state (:meth:`FlightPlanner.nominal_path`): its initial theta2 acceleration is the
one that gives the foot an upward acceleration, and it is the path L_d was computed for.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from pinhop.control.flight_plan import (
    FlightPlanner,
    NoTouchdownError,
    Theta2Path,
    exact_momentum,
    landing_time,
)
from pinhop.control.liftoff_plan import LiftoffPlan, default_flight_planner
from pinhop.errors import ControllerError, PinhopError, SingularityError
from pinhop.model import Acrobot
from pinhop.outputs import (
    BlendReference,
    ComElevationOutput,
    JointOutput,
    OffsetOutput,
    Output,
    affine_dynamics_full,
    lie_derivatives,
    stabilised_torque,
)
from pinhop.simulate import Event

__all__ = ["LiftoffController", "PathHandover", "PredictedLiftoff", "predict_liftoff"]


@dataclass(frozen=True)
class PredictedLiftoff:
    """The end of a predicted stance.

    Attributes:
        t: lift-off time [s] (nan if none before the horizon).
        q: configuration at lift-off.
        v: velocity at lift-off.
        reason: "liftoff", "ground" (elbow or tip touched) or "horizon".
    """

    t: float
    q: np.ndarray
    v: np.ndarray
    reason: str


def predict_liftoff(
    robot: Acrobot,
    output: Output,
    gains: tuple[float, float],
    q0: np.ndarray,
    v0: np.ndarray,
    t0: float,
    horizon: float,
    min_decoupling: float = 1e-3,
) -> PredictedLiftoff:
    """Predict the stance under the stabilised output-zeroing torque up to lam_z = 0.

    Args:
        robot: the controller's model.
        output: the stance output.
        gains: (k1, k2) of the stabilising term.
        q0: start configuration (4,).
        v0: start velocity (4,).
        t0: start time [s].
        horizon: longest stance to predict [s].
        min_decoupling: raise SingularityError where |L_g L_f h| falls below this.
    """
    limit = robot.torque_limit

    def closed_loop(t: float, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(a, lam) of the stance under the clipped stabilised output-zeroing torque."""
        q, v = y[:4], y[4:]
        dyn = affine_dynamics_full(robot, q, v, "stance")
        grad = output.jacobian(q, t)
        h_dot = grad @ v + output.dt(q, t)
        free = grad @ dyn.a0 + output.drift(q, v, t)
        decoupling = grad @ dyn.b
        if abs(decoupling) < min_decoupling:
            raise SingularityError(
                f"predicted stance reaches |L_g L_f h| = {abs(decoupling):.2e} < "
                f"{min_decoupling} at t={t:.6f} s, q={q}"
            )
        tau = -(free + gains[0] * output.value(q, t) + gains[1] * h_dot) / decoupling
        tau = float(np.clip(tau, -limit, limit))
        return dyn.a0 + dyn.b * tau, dyn.lam0 + dyn.lam_b * tau

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[4:], closed_loop(t, y)[0]])

    def normal_force(t: float, y: np.ndarray) -> float:
        return float(closed_loop(t, y)[1][1])

    def ground(t: float, y: np.ndarray) -> float:
        return float(robot.points(y[:4])[1:, 1].min())

    for event in (normal_force, ground):
        event.terminal, event.direction = True, -1.0
    sol = solve_ivp(
        rhs,
        (t0, t0 + horizon),
        np.concatenate([q0, v0]),
        method="DOP853",
        rtol=1e-9,
        atol=1e-9,
        max_step=0.005,
        events=(normal_force, ground),
    )
    for reason, times, states in zip(
        ("liftoff", "ground"), sol.t_events, sol.y_events, strict=True
    ):
        if times.size:
            return PredictedLiftoff(float(times[0]), states[0][:4], states[0][4:], reason)
    return PredictedLiftoff(math.nan, sol.y[:4, -1], sol.y[4:, -1], "horizon")


class PathHandover:
    """Hand-over flight torque: track the flight planner's nominal theta2 path from lift-off.

    The path is planned at the first flight call (the lift-off state); the torque is the
    stabilised output zeroing of h = theta2 - theta2_path(t) in flight (eq. (18) with a
    time-varying reference). Where the lift-off state allows no touchdown in theta_td (a
    perturbed lift-off), it falls back to a PD-like hold of theta2_td (h_fl of (18)).

    Args:
        robot: the acrobot.
        planner: the flight planner (its nominal path family).
        gains: (k1, k2) of the tracking [1/s^2, 1/s].
    """

    def __init__(
        self, robot: Acrobot, planner: FlightPlanner, gains: tuple[float, float] = (400.0, 40.0)
    ) -> None:
        self.robot, self.planner, self.gains = robot, planner, gains
        self.path: Theta2Path | None = None
        self.t_f = math.nan
        self._output: JointOutput | None = None

    def reset(self) -> None:
        """Forget the path (a new flight will plan its own)."""
        self.path, self._output, self.t_f = None, None, math.nan

    def _plan(self, t: float, q: np.ndarray, v: np.ndarray) -> JointOutput:
        """The path output; a hold of theta2_td where no touchdown in theta_td exists."""
        try:
            self.t_f = landing_time(self.robot, q, v, self.planner.theta_td, t, self.planner.maps)
        except NoTouchdownError:
            return JointOutput(self.planner.theta_td[1])
        self.path = self.planner.nominal_path(t, q, v, self.t_f)
        path = self.path

        def reference(time: float) -> tuple[float, float, float]:
            value, rate, accel = path.evaluate(time)
            return float(value), float(rate), float(accel)

        return JointOutput(reference)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """Flight torque [N m]."""
        if self._output is None:
            self._output = self._plan(t, q, v)
        return stabilised_torque(self.robot, self._output, q, v, t, "flight", *self.gains)


class LiftoffController:
    """Stance lift-off controller (section 3.3) with the flight hand-over.

    Args:
        robot: the controller's model.
        plan: the lift-off plan (d_C, x_lo, U_dC).
        gains: (k1, k2) of the residual stabilising term [1/s^2, 1/s].
        replan: re-plan d from the actual start (else: the fixed-d baseline, stabilised output
            zeroing with d = d_C).
        d_window: half-width of the d interval searched when re-planning [m].
        scan_points: offsets scanned in that interval before the bisection.
        blend_fraction: share of the planned arc over which the output offset vanishes [-].
        planner: flight planner (default: one for the plan's theta_td).
    """

    def __init__(
        self,
        robot: Acrobot,
        plan: LiftoffPlan,
        gains: tuple[float, float] = (400.0, 40.0),
        replan: bool = True,
        d_window: float = 0.03,
        scan_points: int = 13,
        blend_fraction: float = 0.5,
        planner: FlightPlanner | None = None,
    ) -> None:
        self.robot, self.plan, self.gains = robot, plan, gains
        self.replan, self.d_window, self.scan_points = replan, d_window, scan_points
        self.blend_fraction = blend_fraction
        self.planner = (
            default_flight_planner(robot, plan.target.theta_td) if planner is None else planner
        )
        self.handover = PathHandover(robot, self.planner)
        self.d = plan.d
        self.output: Output = ComElevationOutput(robot, plan.d, plan.target.phi_d)
        self.started = False
        self.predicted: PredictedLiftoff | None = None
        self.replan_error = ""

    def _blended(self, d: float, t0: float, q: np.ndarray, v: np.ndarray) -> Output:
        """h_lo(theta, d) - r(t), r a cubic from the actual (h, hdot) at t0 to 0."""
        base = ComElevationOutput(self.robot, d, self.plan.target.phi_d)
        lie = lie_derivatives(self.robot, base, q, v, t0, "stance")
        duration = self.blend_fraction * self.plan.arc.duration
        return OffsetOutput(base, BlendReference(t0, duration, lie.h, lie.Lf_h))

    def momentum_miss(self, d: float, t0: float, q: np.ndarray, v: np.ndarray) -> float:
        """L - L_d at the lift-off predicted with offset d (nan if there is none) [kg m^2/s]."""
        horizon = 3.0 * self.plan.arc.duration + 0.2
        try:
            end = predict_liftoff(
                self.robot, self._blended(d, t0, q, v), self.gains, q, v, t0, horizon
            )
            blend_end = t0 + self.blend_fraction * self.plan.arc.duration
            if end.reason != "liftoff" or end.t < blend_end:
                return math.nan  # no lift-off, or one before h_lo is back on the line
            desired = exact_momentum(
                self.robot, end.q, end.v, self.plan.target.theta_td, self.planner
            )
        except PinhopError:  # singular output on the way, or no touchdown in theta_td
            return math.nan
        self.predicted = end
        return self.robot.angular_momentum(end.q, end.v) - desired

    def start(self, t0: float, q: np.ndarray, v: np.ndarray) -> None:
        """Set up the stance output from the actual state.

        With ``replan``: d is scanned over d_C +- ``d_window`` and a sign change of
        :meth:`momentum_miss` is bisected (a step into an undefined region stops the bisection
        at the best end). If there is none, the controller keeps the fixed-d baseline and the
        reason in ``replan_error``.
        """
        self.started = True
        if not self.replan:
            return
        grid = self.plan.d + np.linspace(-self.d_window, self.d_window, self.scan_points)
        values = np.array([self.momentum_miss(d, t0, q, v) for d in grid])
        finite = np.isfinite(values)
        brackets = [
            k
            for k in range(len(grid) - 1)
            if finite[k] and finite[k + 1] and values[k] * values[k + 1] <= 0.0
        ]
        if not brackets:
            self.replan_error = (
                f"no d in [{grid[0]:.3f}, {grid[-1]:.3f}] m makes L = L_d at the predicted "
                f"lift-off (L - L_d = {np.array2string(values, precision=3)})"
            )
            return
        k = min(brackets, key=lambda k: abs(grid[k] + grid[k + 1] - 2.0 * self.plan.d))
        (low, f_low), (high, f_high) = (grid[k], values[k]), (grid[k + 1], values[k + 1])
        while high - low > 1e-6:
            middle = 0.5 * (low + high)
            f_middle = self.momentum_miss(middle, t0, q, v)
            if not math.isfinite(f_middle):
                break
            if f_middle * f_low <= 0.0:
                high, f_high = middle, f_middle
            else:
                low, f_low = middle, f_middle
        self.d = float(low if abs(f_low) < abs(f_high) else high)
        self.output = self._blended(self.d, t0, q, v)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] in "stance" (lift-off control) or "flight" (hand-over)."""
        if phase == "flight":
            return self.handover.torque(t, q, v)
        if phase != "stance":
            raise ControllerError(f"{phase=}, expected 'stance' or 'flight'")
        if not self.started:
            self.start(t, q, v)
        return stabilised_torque(self.robot, self.output, q, v, t, "stance", *self.gains)

    def on_event(self, event: Event) -> None:
        """Reset the flight hand-over at a touchdown."""
        if event.kind == "touchdown":
            self.handover.reset()
