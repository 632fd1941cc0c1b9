"""The gait's controller: the mode machine of the planned cycle and its torque tick
(:mod:`pinhop.gait` describes it; its identification and re-planning are in
:mod:`pinhop.gait.identification` and :mod:`pinhop.gait.replanning`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.contact.pinned import PinnedStance
from pinhop.control.landing import LandingClock
from pinhop.control.qp.solver import StanceQP
from pinhop.control.qp.terms import SolverError, stance_affine
from pinhop.control.retouch import RetouchChooser, RetouchPredictor
from pinhop.control.tracking import LQRWeights, PhaseTracker, RestBalance
from pinhop.errors import InfeasibleError, PlanningError
from pinhop.gait.identification import adopt, explained, identify, identify_stance
from pinhop.gait.replanning import (
    longest_a,
    off_plan,
    replan_b,
    replan_flight,
    replan_phase_a,
    replan_pushed_a,
    replan_pushed_b,
    resume,
    track_replanned_a,
    trackable,
)
from pinhop.gait.tuning import (
    _DEFAULT_WEIGHTS,
    _FLIGHT_CHECKS,
    _RELEASE_GRACE,
    HOLD_FREQUENCY,
    IDENTIFY_FLIGHT,
    IDENTIFY_STANCE,
    QP_FRICTION,
)
from pinhop.plan.command import PlanSettings, least_normal_force
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.replan import (
    FlightReplanner,
    PhaseBReplanner,
    TailReplanner,
)
from pinhop.robot.identify import BaseParameters, MotionRecord
from pinhop.robot.model import Acrobot, AcrobotParams
from pinhop.robot.symbolic import SymbolicAcrobot
from pinhop.sim.trajectory import Event

__all__ = ["GaitController"]


@dataclass
class Miss:
    """A purpose a controller could not meet, and what it did instead."""

    t: float
    mode: str
    what: str


class GaitController:
    """The tracking controller of the planned cycle (module docstring).

    Args:
        model: the robot the controller believes in (the plan's robot).
        plan: the gait plan.
        weights: LQR weights per mode ("B", "F", "A", "rest").
        dt: grid of the gains [s].
        identify: identify the robot from the first phase B and flight and, if it is not the
            model, re-plan the gait on it (:meth:`_identify`).
    """

    def __init__(
        self,
        model: Acrobot,
        plan: GaitPlan,
        weights: dict[str, LQRWeights] | None = None,
        dt: float = 1e-3,
        identify: bool = True,
    ) -> None:
        self._weights = {**_DEFAULT_WEIGHTS, **(weights or {})}
        self._dt = dt
        self._build(model, plan)
        self.mode, self.t_mode = "rest", 0.0
        self._flight_start = 0.0
        self._foot_liftoff = np.zeros(2)
        self._flight_checks: list[float] = []
        self.cycle_end = sum(plan.durations.values())
        self.release_due = plan.durations["B"]  # the current cycle's torque step is due [s]
        self.misses: list[Miss] = []
        self.log: list[tuple[float, str]] = []
        self.touchdown_t: float | None = None  # the current cycle's planned touchdown [s]
        self.release_t: float | None = None  # the current cycle's torque step [s]
        # the motion recorded for the identification, until it is done (None then)
        self._record: MotionRecord | None = MotionRecord() if identify else None
        self.identified: AcrobotParams | None = None  # the model adopted from the record
        self._stance_due = identify  # phase B's model is still to be identified
        self._settings = plan.settings  # the planner's settings, the user's
        self._cautious = False  # on a plan with the margin of the mass's prior (MASS_PRIOR)
        self._interrupted: tuple[str, float] | None = None  # (mode, its t_mode) of a push

    def _build(self, model: Acrobot, plan: GaitPlan) -> None:
        """Everything that depends on the model and its plan: the trackers, the re-planners,
        the stance QP, the re-touchdown chooser, the landing clock."""
        self.model, self.plan = model, plan
        weights, dt = self._weights, self._dt
        symbolic = SymbolicAcrobot(model)
        self.rest = RestBalance(plan, symbolic, weights["rest"], dt)
        flight = PhaseTracker(plan, model, symbolic, "F", weights["F"], dt)
        self._nominal_a = PhaseTracker(plan, model, symbolic, "A", weights["A"], dt, self.rest.cost)
        self._nominal_b = PhaseTracker(plan, model, symbolic, "B", weights["B"], dt)
        self.trackers = {"B": self._nominal_b, "F": flight, "A": self._nominal_a}
        self._b_replanner = PhaseBReplanner(model, plan)
        self._tail_replanner = TailReplanner(model, plan)
        # this cycle's plan (the nominal one, or a phase B re-plan's) and its flight's tracker
        self._cycle_plan, self._cycle_f = plan, flight
        self._nominal_f = flight
        self._a_plan = plan  # the plan whose phase A a phase A re-plan starts from
        self._flight_replanner = FlightReplanner(model, plan)
        self._expected_a = self._nominal_a  # phase A as planned for this cycle's touchdown
        self._symbolic = symbolic
        command = plan.command
        lambda_min = least_normal_force(command, model)
        self.qp = StanceQP(model, lambda_min=lambda_min, mu=QP_FRICTION * command.mu)
        self.retouch = RetouchChooser(RetouchPredictor(model, command.mu), HOLD_FREQUENCY)
        self._retouch_ground = 0.0  # [m] the ground under an unplanned flight's take-off foot
        self._stance = PinnedStance(model)
        self._landing = LandingClock(model, plan, 0.0)
        self._flight_plan = plan
        # a flight re-plan leaves the plan's shortest rest, as the cycle plan does (a longer
        # phase A is cheaper, and a re-plan would otherwise trade the landing for it)
        self._rest_min = plan.settings.durations["rest"][0]

    def _enter(self, t: float, mode: str) -> None:
        self.mode, self.t_mode = mode, t
        self.log.append((t, mode))

    def start_cycle(self, t: float) -> None:
        """Phase B begins at t [s]; the cycle ends at t + the plan's cycle time."""
        self._enter(t, "B")
        self.trackers["B"], self._cycle_plan, self._cycle_f = (
            self._nominal_b,
            self.plan,
            self._nominal_f,
        )
        self.trackers["F"], self._expected_a = self._nominal_f, self._nominal_a
        self._a_plan = self.plan
        self.cycle_end = t + sum(self.plan.durations.values())
        self.release_due = t + self.plan.durations["B"]
        self.touchdown_t = self.release_t = None

    @property
    def identification_due(self) -> float:
        """Just after the tick at which phase B's robot is identified [s]
        (:data:`IDENTIFY_STANCE`; its re-plan may move the release), inf if it is not due."""
        if self._stance_due and self.mode == "B":
            return self.t_mode + IDENTIFY_STANCE + 1.5 * self._dt
        return math.inf

    @property
    def phase_a_end(self) -> float:
        """When the current phase A reaches x_eq [s] (after a touchdown)."""
        return self.t_mode + self.trackers["A"].duration

    def release(self, t: float) -> None:
        """The plan's torque step at t [s]: from now on the flight's first torque (the
        simulator's lift-off follows where the contact would have to pull)."""
        self._enter(t, "release")
        self.release_t = t

    def note(self, t: float, what: str) -> None:
        """Record at t [s] a purpose missed, or a departure from the plan (a miss)."""
        self._miss(t, what)

    def _miss(self, t: float, what: str) -> None:
        """Record a miss; one repeated within a stay in a mode (a limit met at every tick) is
        recorded once, one repeated in a later stay (the same re-plan in the next cycle) again."""
        last = self.misses[-1] if self.misses else None
        entered = self.log[-1][0] if self.log else -math.inf
        if last is None or last.what != what or last.mode != self.mode or last.t < entered:
            self.misses.append(Miss(t, self.mode, what))

    def on_event(self, event: Event) -> None:
        if event.kind == "push" and self._record is not None:
            self._record.interrupt()
        if self._off_plan(event):
            return
        if event.kind == "liftoff":
            self._enter(event.t, "F")
            self._start_flight(event)
        elif event.kind == "touchdown":
            self.touchdown_t = event.t
            self._enter(event.t, "A")
            self._replan_phase_a(event)

    def _start_flight(self, event: Event) -> None:
        """At the lift-off: the nominal flight, re-planned if the launch is off the plan."""
        self._foot_liftoff = self.model.foot_position(event.q)
        self._flight_checks = [event.t + f * self.plan.durations["F"] for f in _FLIGHT_CHECKS]
        self.trackers["F"], self._flight_plan, self._flight_start = (
            self._cycle_f,
            self._cycle_plan,
            event.t,
        )
        self._landing = LandingClock(self.model, self._cycle_plan, self._foot_liftoff[1])
        self._replan_flight(event.t, event.q, event.v, self._cycle_f.x_ref[0], None)

    def _replan_flight(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        reference: np.ndarray | None,
        torque: float | None,
        may_jump: bool = False,
    ) -> bool:
        return replan_flight(self, t, q, v, reference, torque, may_jump)

    def _identify_stance(self, t: float, x: tuple[float, float, float, float]) -> None:
        identify_stance(self, t, x)

    def _explained(self, base: BaseParameters, record: MotionRecord) -> bool:
        return explained(self, base, record)

    def _adopt(self, t: float, robot: Acrobot, settings: PlanSettings, what: str) -> bool:
        return adopt(self, t, robot, settings, what)

    def _identify(self, t: float, q: np.ndarray, v: np.ndarray, torque: float) -> None:
        identify(self, t, q, v, torque)

    def _track_flight(self, plan: GaitPlan) -> bool:
        """Track the flight and phase A of ``plan`` on the model (False if its feedback
        cannot follow them)."""
        try:
            flight, expected_a = self._tracker(plan, "F"), self._tracker(plan, "A")
        except PlanningError:
            return False
        self.trackers["F"], self._expected_a = flight, expected_a
        self._flight_plan, self._a_plan = plan, plan
        self._landing = LandingClock(self.model, plan, self._foot_liftoff[1])
        return True

    def _tracker(self, plan: GaitPlan, name: str) -> PhaseTracker:
        """The TVLQR along phase ``name`` of ``plan`` (phase A ends in the rest's cost)."""
        terminal = self.rest.cost if name == "A" else None
        return PhaseTracker(
            plan, self.model, self._symbolic, name, self._weights[name], self._dt, terminal
        )

    def _replan_phase_a(self, event: Event) -> None:
        replan_phase_a(self, event)

    def _off_plan(self, event: Event) -> bool:
        return off_plan(self, event)

    def _resume(self, event: Event) -> None:
        resume(self, event)

    def _replan_pushed_b(self, event: Event) -> None:
        replan_pushed_b(self, event)

    def _replan_b(self, t: float, x: np.ndarray, elapsed: float) -> None:
        replan_b(self, t, x, elapsed)

    def _replan_pushed_a(self, event: Event) -> None:
        replan_pushed_a(self, event)

    def _longest_a(self, t: float) -> float:
        return longest_a(self, t)

    def _track_replanned_a(self, t: float, x: np.ndarray, latest: float) -> None:
        track_replanned_a(self, t, x, latest)

    def _trackable(self, tracker: PhaseTracker) -> bool:
        return trackable(self, tracker)

    def _hold_reference(self, t: float) -> tuple[float, float]:
        """The unplanned flight's elbow reference at t [s], (theta2 [rad], its rate [rad/s]):
        the interrupted phase's reference at its time (the rest's: theta_eq at rest)."""
        assert self._interrupted is not None  # set with the mode
        mode, t_mode = self._interrupted
        if mode == "rest":
            return float(self.plan.theta_eq[1]), 0.0
        x_ref = self.trackers[mode].reference(t - t_mode)[0]
        return float(x_ref[1]), float(x_ref[3])

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        state = q.tolist(), v.tolist()  # the tick's one conversion: floats from here on
        _, _, theta1, theta2 = state[0]
        _, _, rate1, rate2 = state[1]
        x = (theta1, theta2, rate1, rate2)
        s = t - self.t_mode
        if phase == "flight" and self.mode == "unplanned":
            angle, rate = self._hold_reference(t)
            return self.retouch.torque(q, v, angle, rate, self._retouch_ground)
        if phase == "flight":
            return self._clip(self._flight_torque(t, q, v, state, x))
        mode = self.mode
        if mode == "release":
            if s >= _RELEASE_GRACE:
                self._miss(t, "the torque step did not release the foot")
            return self._clip(self.trackers["F"].torque(0.0, x))
        if mode == "A" and s >= self.trackers["A"].duration:
            self._enter(t, "rest")
            mode = "rest"
        if mode == "rest":
            desired = self.rest.torque(x)
        else:
            desired = self.trackers[mode].torque(s, x)
        tau = self._through_qp(t, state, desired)
        if mode == "B" and self._record is not None:
            self._record.stance(t, x, tau)
            if self._stance_due and self._record.stance_time >= IDENTIFY_STANCE:
                self._identify_stance(t, x)
        return tau

    def _flight_torque(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        state: tuple[list[float], list[float]],
        x: tuple[float, float, float, float],
    ) -> float:
        """The flight's TVLQR on the plan's path re-timed so that its end, the touchdown
        posture, comes at the predicted touchdown (the paper's t_f, section 4); ``state`` is
        (q, v) as lists (the landing clock's arithmetic on floats)."""
        flight = self.trackers["F"]
        if self.mode != "F":
            return flight.torque(0.0, x)
        if self._record is not None:
            self._record.flight(t, state[0])
            if self._record.flight_time >= IDENTIFY_FLIGHT:
                s_ref, rate = self._landing.progress(t - self._flight_start, *state)
                self._identify(t, q, v, flight.torque(s_ref, x, rate))
                flight = self.trackers["F"]
        if self._flight_checks and t >= self._flight_checks[0]:
            self._flight_checks.pop(0)
            s_ref, rate = self._landing.progress(t - self._flight_start, *state)
            reference, _, _ = flight.reference(s_ref)
            reference[2:] *= rate
            self._replan_flight(t, q, v, reference, flight.torque(s_ref, x, rate))
            flight = self.trackers["F"]
        s_ref, rate = self._landing.progress(t - self._flight_start, *state)
        return flight.torque(s_ref, x, rate)

    def _clip(self, tau: float) -> float:
        limit = self.model.torque_limit
        return limit if tau > limit else -limit if tau < -limit else tau

    def _through_qp(
        self, t: float, state: tuple[list[float], list[float]], desired: float
    ) -> float:
        """The stance QP's torque nearest to ``desired`` that keeps the contact (eq. (6)) at
        the state (q, v) as lists."""
        q, v = state
        try:
            return self.qp.nearest_torque(q, v, desired)
        except InfeasibleError:
            self._miss(t, "no torque keeps the stance contact (QP infeasible)")
            return self._clip(desired)
        except SolverError:
            # the QP's optimum is the clip of the desired torque to its feasible interval
            self._miss(t, "proxsuite did not converge; the closed-form optimum was used")
            affine = stance_affine(self.model, np.array(q), np.array(v))
            interval = self.qp.torque_interval(affine)
            return min(max(desired, interval.low), interval.high)
