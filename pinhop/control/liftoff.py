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
   and d is solved so that L = L_d at that lift-off (brentq on L - L_d(x_lo)), with L_d the exact
   momentum of the flight planner's nominal path from that lift-off state.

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
from scipy.optimize import brentq

from pinhop.contact import stance_dynamics
from pinhop.control.flight_plan import FlightPlanner, Theta2Path, exact_momentum, landing_time
from pinhop.control.liftoff_plan import LiftoffPlan
from pinhop.errors import ControllerError, PinhopError, PlanningError
from pinhop.model import Acrobot
from pinhop.outputs import (
    BlendReference,
    ComElevationOutput,
    JointOutput,
    OffsetOutput,
    Output,
    lie_derivatives,
    stabilised_torque,
)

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
    """
    limit = robot.torque_limit

    def torque(t: float, y: np.ndarray) -> float:
        tau = stabilised_torque(robot, output, y[:4], y[4:], t, "stance", *gains)
        return float(np.clip(tau, -limit, limit))

    def rhs(t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate([y[4:], stance_dynamics(robot, y[:4], y[4:], torque(t, y)).a])

    def normal_force(t: float, y: np.ndarray) -> float:
        return float(stance_dynamics(robot, y[:4], y[4:], torque(t, y)).lam[1])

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
    time-varying reference).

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

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> float:
        """Flight torque [N m]."""
        if self._output is None:
            self.t_f = landing_time(self.robot, q, v, self.planner.theta_td, t, self.planner.maps)
            self.path = self.planner.nominal_path(t, q, v, self.t_f)
            path = self.path

            def reference(time: float) -> tuple[float, float, float]:
                value, rate, accel = path.evaluate(time)
                return float(value), float(rate), float(accel)

            self._output = JointOutput(reference)
        return stabilised_torque(self.robot, self._output, q, v, t, "flight", *self.gains)


class LiftoffController:
    """Stance lift-off controller (section 3.3) with the flight hand-over.

    Args:
        robot: the controller's model.
        plan: the lift-off plan (d_C, x_lo, U_dC).
        gains: (k1, k2) of the residual stabilising term [1/s^2, 1/s].
        replan: re-plan d and the output offset from the actual start (else: the fixed-d
            baseline, stabilised output zeroing with d = d_C).
        d_window: half-width of the d interval searched when re-planning [m].
        blend_fraction: share of the planned arc over which the output offset vanishes [-].
        planner: flight planner (default: one for the plan's theta_td).
    """

    def __init__(
        self,
        robot: Acrobot,
        plan: LiftoffPlan,
        gains: tuple[float, float] = (400.0, 40.0),
        replan: bool = True,
        d_window: float = 0.08,
        blend_fraction: float = 0.5,
        planner: FlightPlanner | None = None,
    ) -> None:
        self.robot, self.plan, self.gains = robot, plan, gains
        self.replan, self.d_window, self.blend_fraction = replan, d_window, blend_fraction
        self.planner = FlightPlanner(robot, plan.target.theta_td) if planner is None else planner
        self.handover = PathHandover(robot, self.planner)
        self.output: Output | None = None
        self.d = plan.d
        self.predicted: PredictedLiftoff | None = None
        self.replan_error = ""

    def _output_for(self, d: float, t0: float, q: np.ndarray, v: np.ndarray) -> Output:
        base = ComElevationOutput(self.robot, d, self.plan.target.phi_d)
        lie = lie_derivatives(self.robot, base, q, v, t0, "stance")
        duration = self.blend_fraction * self.plan.arc.duration
        return OffsetOutput(base, BlendReference(t0, duration, lie.h, lie.Lf_h))

    def start(self, t0: float, q: np.ndarray, v: np.ndarray) -> None:
        """Set up the stance output from the actual state (re-plan d when ``replan``).

        If no d in the window meets B at the predicted lift-off, the controller falls back to
        the fixed-d baseline and keeps the reason in ``replan_error``.
        """
        if not self.replan:
            self.output = ComElevationOutput(self.robot, self.plan.d, self.plan.target.phi_d)
            return
        horizon = 3.0 * self.plan.arc.duration + 0.2

        def miss(d: float) -> float:
            try:
                output = self._output_for(d, t0, q, v)
                end = predict_liftoff(self.robot, output, self.gains, q, v, t0, horizon)
                if end.reason != "liftoff":
                    return math.nan
                desired = exact_momentum(
                    self.robot, end.q, end.v, self.plan.target.theta_td, self.planner
                )
            except PinhopError:  # singular output, no touchdown in theta_td
                return math.nan
            self.predicted = end
            return self.robot.angular_momentum(end.q, end.v) - desired

        try:
            self.d = self._solve_offset(miss)
        except PlanningError as exc:  # no re-plan meets B: fall back to the fixed-d baseline
            self.replan_error = str(exc)
            self.output = ComElevationOutput(self.robot, self.plan.d, self.plan.target.phi_d)
            return
        self.output = self._output_for(self.d, t0, q, v)

    def _solve_offset(self, miss) -> float:
        """d with miss(d) = 0 near d_C: scan the window, then brentq on a sign change."""
        d_c = self.plan.d
        grid = d_c + np.linspace(-self.d_window, self.d_window, 9)
        values = np.array([miss(d) for d in grid])
        brackets = [
            k
            for k in range(len(grid) - 1)
            if np.isfinite(values[k])
            and np.isfinite(values[k + 1])
            and values[k] * values[k + 1] <= 0
        ]
        if not brackets:
            raise PlanningError(
                f"no d in [{grid[0]:.3f}, {grid[-1]:.3f}] m makes L = L_d at the predicted "
                f"lift-off (L - L_d = {np.array2string(values, precision=3)})"
            )
        k = min(brackets, key=lambda k: abs(grid[k] + grid[k + 1] - 2 * d_c))
        return brentq(miss, grid[k], grid[k + 1], xtol=1e-10)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] in "stance" (lift-off control) or "flight" (hand-over)."""
        if phase == "flight":
            return self.handover.torque(t, q, v)
        if phase != "stance":
            raise ControllerError(f"{phase=}, expected 'stance' or 'flight'")
        if self.output is None:
            self.start(t, q, v)
        return stabilised_torque(self.robot, self.output, q, v, t, "stance", *self.gains)

    def on_event(self, event) -> None:
        """Reset the flight hand-over at a touchdown."""
        if event.kind == "touchdown":
            self.handover.reset()
