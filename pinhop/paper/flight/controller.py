"""Attitude control in flight (paper section 4): land in the posture theta_td at t_f.

The paper's reference (17) is the zero dynamics of the output h_fl = theta2 - theta2_td under
its output-zeroing input c_fl (18) (:func:`flight_reference`, :func:`flight_zeroing_torque`):
with theta2 held, theta1 turns at the constant rate L / K1(theta2_td). Stabilising (17) alone
cannot correct theta1: on h_fl = 0 the torque has no say over theta1 (the zero dynamics drift),
and "output regulation and backstepping" towards (17) from a lift-off state that is not on it
is the finite-time boundary-value problem this module solves instead. The
:class:`FlightController` tracks a planned theta2 path (:mod:`pinhop.paper.flight`) that
ends on (17) at t_s < t_f and whose swing makes theta1 arrive at theta1_td at the ballistic
landing time t_f; the tracking torque is the stabilised output-zeroing input of the time-varying
output theta2 - r(t) (eq. (18) with a moving reference). It re-plans from the current state
(re-computing t_f from the actual CoM) when its prediction of the landing posture or time
drifts. With a planner that lands with the elbow moving (``FlightPlanner(...,
theta2_rate_td=w)``) the path's tail takes theta2 to (theta2_td, w) at t_f and the same tracking
lands with that rate (after t_f, if the touchdown is late, the reference keeps the rate w).
:class:`PDHoldController` is the baseline: a PD hold of theta2_td from lift-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.errors import ControllerError, InfeasibleError
from pinhop.paper.flight.maps import NoTouchdownError, flight_rotation
from pinhop.paper.flight.planner import FlightPlan, FlightPlanner
from pinhop.paper.outputs import JointOutput, output_zeroing_torque, stabilised_torque
from pinhop.robot.model import Acrobot

__all__ = [
    "STALE_AFTER",
    "FlightController",
    "FlightReference",
    "PDHoldController",
    "flight_output",
    "flight_reference",
    "flight_zeroing_torque",
]

STALE_AFTER = 0.1  # [s] a plan is dropped this long after its t_f (a new flight has begun)


def flight_output(theta2_td: float) -> JointOutput:
    """The flight output h_fl = theta2 - theta2_td of eq. (18)."""
    return JointOutput(float(theta2_td))


def flight_zeroing_torque(robot: Acrobot, q: np.ndarray, v: np.ndarray, theta2_td: float) -> float:
    """The output-zeroing input c_fl = -L_f^2 h_fl / L_g L_f h_fl of eq. (18) [N m]."""
    return output_zeroing_torque(robot, flight_output(theta2_td), q, v, 0.0, "flight")


@dataclass(frozen=True)
class FlightReference:
    """The reference trajectory (17): theta2 held at theta2_td, theta1 at a constant rate.

    Attributes:
        theta_td: touchdown posture (theta1_td, theta2_td) [rad].
        rate1: L / K1(theta2_td) [rad/s].
        t_f: landing time [s].
    """

    theta_td: tuple[float, float]
    rate1: float
    t_f: float

    def __call__(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(theta_d, thetadot_d) at time(s) t, each stacked (..., 2) [rad, rad/s]."""
        t = np.asarray(t, dtype=float)
        theta1 = self.theta_td[0] + self.rate1 * (t - self.t_f)
        theta = np.stack([theta1, np.full_like(theta1, self.theta_td[1])], axis=-1)
        rate = np.stack([np.full_like(theta1, self.rate1), np.zeros_like(theta1)], axis=-1)
        return theta, rate


def flight_reference(
    robot: Acrobot, theta_td: tuple[float, float], momentum: float, t_f: float
) -> FlightReference:
    """The reference (17) for angular momentum L = ``momentum`` [kg m^2/s] landing at t_f [s]."""
    k1_td = robot.K1(np.array([0.0, 0.0, float(theta_td[0]), float(theta_td[1])]))
    return FlightReference((float(theta_td[0]), float(theta_td[1])), momentum / k1_td, t_f)


class FlightController:
    """Closed-loop flight controller: planned theta2 swing, tracked by output zeroing.

    Call it from the simulator (``torque(t, q, v, phase)``, ``on_event``). At the first flight
    call after a lift-off it plans from the actual state (the first torque gives the foot the
    planner's clean lift-off acceleration); every ``check_period`` it predicts theta1(t_f) and
    t_f from the current state and re-plans when they drift by more than the tolerances. After
    touchdown (stance) it holds theta2_td by PD until another controller takes over. A re-plan
    that finds no feasible path keeps the current plan (the reason is kept in ``replan_errors``).

    Args:
        robot: the acrobot (its model is the controller's model).
        theta_td: touchdown posture (theta1_td, theta2_td) [rad].
        planner: the planner (default settings if omitted).
        natural_frequency: bandwidth of the theta2 tracking error dynamics [rad/s].
        check_period: time between prediction checks [s].
        angle_tolerance: predicted theta1(t_f) error that triggers a re-plan [rad].
        time_tolerance: change of the predicted t_f that triggers a re-plan [s].
        min_replan_time: no re-plan when less flight than this is left [s].
        strict: raise when the first plan finds theta_td unreachable; else fly the plan that
            lands nearest to it, or hold theta2_td by PD while no touchdown in theta_td lies
            ahead (e.g. a flight that starts on the ground, or a landing long overdue).
    """

    def __init__(
        self,
        robot: Acrobot,
        theta_td: tuple[float, float],
        planner: FlightPlanner | None = None,
        natural_frequency: float = 40.0,
        check_period: float = 0.01,
        angle_tolerance: float = math.radians(0.05),
        time_tolerance: float = 5e-4,
        min_replan_time: float = 0.05,
        strict: bool = True,
    ) -> None:
        if not natural_frequency > 0.0:
            raise ControllerError(f"{natural_frequency=}, expected > 0 [rad/s]")
        self.robot = robot
        self.planner = FlightPlanner(robot, theta_td) if planner is None else planner
        self.theta_td = self.planner.theta_td
        self.k1 = natural_frequency**2
        self.k2 = 2.0 * natural_frequency
        self.check_period = check_period
        self.angle_tolerance = angle_tolerance
        self.time_tolerance = time_tolerance
        self.min_replan_time = min_replan_time
        self.strict = strict
        self.plans: list[FlightPlan] = []
        self.replan_errors: list[tuple[float, str]] = []
        self._flight: list[tuple[FlightPlan, JointOutput]] = []
        self._next_check = -math.inf
        self._stance_hold = PDHoldController(self.theta_td[1])
        self._phase: str | None = None
        self._holding = False  # no touchdown in theta_td ahead: PD hold (strict=False)

    @property
    def plan(self) -> FlightPlan | None:
        """The latest plan of the current flight (None before a flight)."""
        return self._flight[-1][0] if self._flight else None

    def on_event(self, event: object) -> None:
        """A touchdown ends the flight; a lift-off starts one (the plan made at it is kept)."""
        kind = getattr(event, "kind", None)
        if kind == "touchdown" or (
            kind == "liftoff"
            and not (self.plan is not None and self.plan.path.t0 == getattr(event, "t", None))
        ):
            self._flight = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] at time t [s] in state (q, v).

        The torque at t tracks the latest plan made at or before t (so that re-evaluations at
        earlier times, as the simulator's logging does, give the applied torque). A flight call
        after a stance call, or later than t_f + ``STALE_AFTER``, starts a new flight (so the
        controller also works without ``on_event``).
        """
        previous, self._phase = self._phase, phase
        if phase != "flight":
            return self._stance_hold.torque(t, q, v, phase)
        if self._flight and (previous == "stance" or t > self._flight[-1][0].t_f + STALE_AFTER):
            self._flight = []
        if not self._flight:
            try:
                self._replan(t, q, v, None, self.strict)
            except NoTouchdownError as exc:
                if self.strict:
                    raise
                if not self._holding:  # the first failed plan of this hold is kept
                    self.replan_errors.append((t, str(exc)))
                self._holding = True
                return self._stance_hold.torque(t, q, v, phase)
            self._holding = False
        elif t >= self._next_check:
            self._check(t, q, v)
        output = next(
            (out for plan, out in reversed(self._flight) if plan.path.t0 <= t), self._flight[0][1]
        )
        return stabilised_torque(self.robot, output, q, v, t, "flight", self.k1, self.k2)

    def predicted_landing(self, t: float, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(theta1(t_f) [rad], t_f [s]) if the current plan is followed from (q, v) at t.

        Raises:
            ControllerError: there is no plan (no flight yet).
        """
        plan = self.plan
        if plan is None:
            raise ControllerError("no flight plan yet: the landing is predicted during a flight")
        a, b = flight_rotation(self.robot, plan.path, plan.t_f, self.planner.maps, t)
        theta2_ref = plan.path(t)[0]
        k1, k2 = self.planner.maps.K(float(q[3]))
        # the path's B starts from theta2_ref(t); the actual theta2 differs by the tracking error
        b -= float(k2 / k1) * (theta2_ref - float(q[3]))
        theta1_f = float(q[2]) + a * self.robot.angular_momentum(q, v) + b
        return theta1_f, self.planner.landing_time(q, v, t)

    def _check(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self._next_check = t + self.check_period
        plan = self.plan
        assert plan is not None, "the checks run during a flight, which has a plan"
        if plan.t_f - t < self.min_replan_time:
            return
        try:
            theta1_f, t_f = self.predicted_landing(t, q, v)
        except InfeasibleError:
            return
        if (
            abs(theta1_f - plan.theta1_f) > self.angle_tolerance
            or abs(t_f - plan.t_f) > self.time_tolerance
        ):
            try:
                self._replan(t, q, v, plan.path(t)[2], False)
            except InfeasibleError as exc:  # keep flying the current plan
                self.replan_errors.append((t, str(exc)))

    def _replan(
        self, t: float, q: np.ndarray, v: np.ndarray, theta2ddot: float | None, strict: bool
    ) -> None:
        plan = self.planner.plan(t, q, v, theta2ddot, strict)
        self.plans.append(plan)
        self._flight.append((plan, JointOutput(plan.path)))
        self._next_check = t + self.check_period


class PDHoldController:
    """Baseline: hold theta2 at theta2_td by PD from lift-off to touchdown.

    Args:
        theta2_td: held elbow angle [rad].
        kp: stiffness [N m/rad].
        kd: damping [N m s/rad].
    """

    def __init__(self, theta2_td: float, kp: float = 40.0, kd: float = 6.0) -> None:
        self.theta2_td = float(theta2_td)
        self.kp = kp
        self.kd = kd

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m]."""
        return -self.kp * (float(q[3]) - self.theta2_td) - self.kd * float(v[3])
