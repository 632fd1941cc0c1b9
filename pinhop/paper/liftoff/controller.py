"""The closed-loop lift-off controller of section 3.3 (:mod:`pinhop.paper.liftoff.shaping` explains
the re-planned torque shaping it tracks) and the hand-over to the flight.
"""

from __future__ import annotations

import math

import numpy as np

from pinhop.errors import ControllerError
from pinhop.paper.flight.maps import NoTouchdownError, Theta2Path, landing_time
from pinhop.paper.flight.planner import FlightPlanner
from pinhop.paper.liftoff.plan import LiftoffPlan
from pinhop.paper.liftoff.shaping import LiftoffShaping, ShapingSettings, shape_liftoff
from pinhop.paper.liftoff.zero_dynamics import default_flight_planner
from pinhop.paper.outputs import ComElevationOutput, JointOutput, stabilised_torque
from pinhop.robot.model import Acrobot
from pinhop.sim.trajectory import Event

__all__ = ["LiftoffController", "PathHandover"]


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
        gains: (k1, k2) of the output stabilisation / tracking [1/s^2, 1/s].
        replan: re-plan (d, p) from the actual start (:func:`shape_liftoff`); else the fixed-d
            baseline, stabilised output zeroing of h_lo with d = d_C.
        settings: shaping settings of the re-plan.
        planner: flight planner (default: one for the plan's theta_td).
    """

    def __init__(
        self,
        robot: Acrobot,
        plan: LiftoffPlan,
        gains: tuple[float, float] = (400.0, 40.0),
        replan: bool = True,
        settings: ShapingSettings | None = None,
        planner: FlightPlanner | None = None,
    ) -> None:
        self.robot, self.plan, self.gains = robot, plan, gains
        self.replan = replan
        self.settings = ShapingSettings() if settings is None else settings
        self.planner = (
            default_flight_planner(robot, plan.target.theta_td) if planner is None else planner
        )
        self.handover = PathHandover(robot, self.planner)
        self.d = plan.d
        self.output = ComElevationOutput(robot, plan.d, plan.target.phi_d)
        self.shaping: LiftoffShaping | None = None
        self.started = False

    def start(self, t0: float, q: np.ndarray, v: np.ndarray) -> None:
        """Set up the stance from the actual state: with ``replan``, shape it (d, p)."""
        self.started = True
        if not self.replan:
            return
        self.shaping = shape_liftoff(
            self.robot, self.plan, self.planner, t0, q, v, self.settings, self.gains
        )
        self.d = self.shaping.law.d

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] in "stance" (lift-off control) or "flight" (hand-over)."""
        if phase == "flight":
            return self.handover.torque(t, q, v)
        if phase != "stance":
            raise ControllerError(f"{phase=}, expected 'stance' or 'flight'")
        if not self.started:
            self.start(t, q, v)
        if self.shaping is not None:
            return self.shaping.law.torque(t, q, v)
        return stabilised_torque(self.robot, self.output, q, v, t, "stance", *self.gains)

    def on_event(self, event: Event) -> None:
        """Reset the flight hand-over at a touchdown."""
        if event.kind == "touchdown":
            self.handover.reset()
