"""The gait's controller: the mode machine of the planned cycle and its torque tick
(:mod:`pinhop.gait` describes it). Its collaborators decide, it applies: the identification
(:class:`pinhop.gait.identification.Identification`) returns a robot and its plan, the
re-planning (:class:`pinhop.gait.replanning.Replanning`) a plan with its trackers; its stops
are declared by its schedule (:mod:`pinhop.gait.schedule`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.control.landing import LandingClock
from pinhop.control.qp.solver import StanceQP
from pinhop.control.qp.terms import SolverError, stance_affine
from pinhop.control.retouch import RetouchChooser, RetouchPredictor
from pinhop.control.tracking import LQRWeights
from pinhop.errors import InfeasibleError, PlanningError
from pinhop.gait.identification import Identification, Identified
from pinhop.gait.replanning import Replanning, Tracking, near
from pinhop.gait.tuning import (
    _DEFAULT_WEIGHTS,
    _FLIGHT_CHECKS,
    _PUSHED_A_LONGEST,
    _RELEASE_GRACE,
    _REST_LONGEST,
    _REST_MIN,
    HOLD_FREQUENCY,
    IDENTIFY_FLIGHT,
    IDENTIFY_STANCE,
    QP_FRICTION,
)
from pinhop.plan.command import least_normal_force
from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import Acrobot, AcrobotParams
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
            model, re-plan the gait on it (:class:`pinhop.gait.identification.Identification`).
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
        # the identification, with the motion it records, until it is done (None then)
        self.identification = Identification(plan.settings) if identify else None
        self.identified: AcrobotParams | None = None  # the model adopted from the record
        self._interrupted: tuple[str, float] | None = None  # (mode, its t_mode) of a push

    def _build(self, model: Acrobot, plan: GaitPlan) -> None:
        """Everything that depends on the model and its plan: the trackers, the re-planners,
        the stance QP, the re-touchdown chooser, the landing clock."""
        self.model, self.plan = model, plan
        self.tracking = tracking = Tracking(model, plan, self._weights, self._dt)
        self.rest = tracking.rest
        flight = tracking.phase(plan, "F")
        self._nominal_a, self._nominal_b = tracking.phase(plan, "A"), tracking.phase(plan, "B")
        self.trackers = {"B": self._nominal_b, "F": flight, "A": self._nominal_a}
        command = plan.command
        lambda_min = least_normal_force(command, model)
        self.replanning = Replanning(model, plan, tracking, lambda_min)
        # this cycle's plan (the nominal one, or a phase B re-plan's) and its flight's tracker
        self._cycle_plan, self._cycle_f = plan, flight
        self._nominal_f = flight
        self._a_plan = plan  # the plan whose phase A a phase A re-plan starts from
        self._expected_a = self._nominal_a  # phase A as planned for this cycle's touchdown
        self.qp = StanceQP(model, lambda_min=lambda_min, mu=QP_FRICTION * command.mu)
        self.retouch = RetouchChooser(RetouchPredictor(model, command.mu), HOLD_FREQUENCY)
        self._retouch_ground = 0.0  # [m] the ground under an unplanned flight's take-off foot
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
        identification = self.identification
        if identification is not None and identification.stance_due and self.mode == "B":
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
        if event.kind == "push" and self.identification is not None:
            self.identification.record.interrupt()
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
        """The rest of the flight and phase A re-planned from the state at t
        (:meth:`pinhop.gait.replanning.Replanning.flight`) when it is off ``reference`` (the
        tracked flight's state now) by more than :data:`REPLAN_THRESHOLD`; no reference:
        always. ``torque``: the torque now, None at the lift-off. True if re-planned."""
        model = self.model
        x = np.array([q[2], q[3], v[2], v[3]])
        if reference is not None and near(x, reference):
            return False
        latest = self.cycle_end - t - self._landing.remaining(q, v) - self._rest_min
        com = model.com(q) - self._foot_liftoff
        elapsed = self._landing.progress(t - self._flight_start, q, v)[0]
        decision = self.replanning.flight(
            x, com, model.com_velocity(q, v), latest, self._flight_plan, elapsed,
            t - self.t_mode, torque, may_jump,
        )  # fmt: skip
        self._notes(t, decision.notes)
        if decision.plan is None:
            return False
        self.trackers["F"], self._expected_a = decision.trackers["F"], decision.trackers["A"]
        self._flight_plan, self._flight_start = decision.plan, t
        self._landing = LandingClock(model, decision.plan, self._foot_liftoff[1])
        self._a_plan = decision.plan
        return True

    def _notes(self, t: float, notes: tuple[str, ...]) -> None:
        for what in notes:
            self._miss(t, what)

    def _adopt(self, t: float, identified: Identified) -> bool:
        """Every controller rebuilt on the identified robot and its plan (False if none)."""
        if identified.robot is None or identified.plan is None:
            self._notes(t, identified.notes)
            return False
        self._build(identified.robot, identified.plan)
        self.identified = identified.robot.params
        self._notes(t, identified.notes)
        return True

    def _identify_stance(self, t: float, x: tuple[float, float, float, float]) -> None:
        """After :data:`IDENTIFY_STANCE` of the first phase B: phase B's robot identified
        (:meth:`pinhop.gait.identification.Identification.stance`) and, if adopted, the rest
        of phase B re-planned on it from x at t [s] to its release state."""
        assert self.identification is not None  # called while identifying
        if not self._adopt(t, self.identification.stance(self.model, self.plan)):
            return
        self.release_due = self.t_mode + self.plan.durations["B"]
        self.cycle_end = self.t_mode + sum(self.plan.durations.values())
        self._replan_b(t, np.array(x), t - self.t_mode)

    def _identify(self, t: float, q: np.ndarray, v: np.ndarray, torque: float) -> None:
        """After :data:`IDENTIFY_FLIGHT` of the first flight: the robot identified
        (:meth:`pinhop.gait.identification.Identification.flight`; the identification ends)
        and, if adopted, the rest of this flight re-planned with phase A on it from the state
        now, warm-started from the flight launched, else from the identified robot's own plan
        (each alone failed on some plants); it may need another torque than ``torque``, the
        flight's now."""
        identification, self.identification = self.identification, None
        assert identification is not None  # called while identifying
        identified = identification.flight(self.model, self.plan)
        launched = self._flight_plan
        if not self._adopt(t, identified):
            return
        for start in (launched, self.plan):
            if self._track_flight(start) and self._replan_flight(
                t, q, v, None, torque, may_jump=True
            ):
                return

    def _track_flight(self, plan: GaitPlan) -> bool:
        """Track the flight and phase A of ``plan`` on the model (False if its feedback
        cannot follow them)."""
        try:
            flight, expected_a = self.tracking.phase(plan, "F"), self.tracking.phase(plan, "A")
        except PlanningError:
            return False
        self.trackers["F"], self._expected_a = flight, expected_a
        self._flight_plan, self._a_plan = plan, plan
        self._landing = LandingClock(self.model, plan, self._foot_liftoff[1])
        return True

    def _replan_phase_a(self, event: Event) -> None:
        """Phase A re-planned from the post-impact state when it is off the planned phase A's
        start by more than :data:`REPLAN_THRESHOLD`; the planned phase A (the nominal one, or
        the flight re-plan's), with its feedback, near the plan or if the re-plan fails."""
        x = _post_impact(event)
        self.trackers["A"] = self._expected_a
        if near(x, self._expected_a.x_ref[0]):
            return
        self._track_replanned_a(event.t, x, self.cycle_end - event.t - _REST_MIN)

    def _off_plan(self, event: Event) -> bool:
        """Handle an event the plan does not have (True if handled): a push that releases
        the foot (at the torque step, taken as the lift-off), a lift-off outside the release
        (an unplanned flight begins), the touchdown of an unplanned flight (the interrupted
        phase resumes), a push the foot holds in phase A or B (the phase re-planned)."""
        released = event.kind == "push" and event.info["released"]
        if released and self.mode == "release":
            self._miss(event.t, "a push released the foot at the torque step: the lift-off")
            self.on_event(Event("liftoff", event.t, event.q, event.info["v_plus"], {}))
        elif released or (event.kind == "liftoff" and self.mode != "release"):
            cause = "a push released the foot" if released else "unplanned lift-off"
            self._miss(event.t, f"{cause}: unplanned flight, the elbow held")
            self._interrupted = (self.mode, self.t_mode)
            self._retouch_ground = float(self.model.foot_position(event.q)[1])
            self._enter(event.t, "unplanned")
        elif event.kind == "touchdown" and self.mode == "unplanned":
            self._resume(event)
        elif event.kind == "push" and self.mode == "A":
            self._replan_pushed_a(event)
        elif event.kind == "push" and self.mode == "B":
            self._replan_pushed_b(event)
        else:
            return False
        return True

    def _resume(self, event: Event) -> None:
        """The touchdown of an unplanned flight: the interrupted phase resumes from the
        post-impact state with the cycle clock kept, phase A or B re-planned from it."""
        assert self._interrupted is not None  # set with the mode
        mode, t_mode = self._interrupted
        self._interrupted = None
        airborne = 1e3 * (event.t - self.t_mode)
        self._miss(event.t, f"touchdown of the unplanned flight after {airborne:.1f} ms")
        self._enter(event.t, mode)
        if mode != "rest":
            self.t_mode = t_mode  # the cycle clock: the phase goes on at its own time
        if mode == "A":
            self._replan_pushed_a(event)
        elif mode == "B":
            self._replan_pushed_b(event)

    def _replan_pushed_b(self, event: Event) -> None:
        """The rest of phase B re-planned from the state after a push the foot held (or its
        unplanned flight's touchdown) when it is off the tracked reference by more than
        :data:`REPLAN_THRESHOLD`: phase B's TVLQR otherwise lets a pushed theta1 drift (0.008
        -> 0.117 rad by the release), and the torque step does not release cleanly."""
        x, elapsed = _post_impact(event), event.t - self.t_mode
        if not near(x, self.trackers["B"].reference(elapsed)[0]):
            self._replan_b(event.t, x, elapsed)

    def _replan_b(self, t: float, x: np.ndarray, elapsed: float) -> None:
        """The rest of phase B re-planned from x = (theta, theta_dot) at t [s], ``elapsed``
        [s] into phase B (:meth:`pinhop.gait.replanning.Replanning.phase_b`): the release
        moved as it says, the cycle as much shorter or longer."""
        current = self._cycle_plan
        decision = self.replanning.phase_b(t, x, self.release_due, current, elapsed)
        self._notes(t, decision.notes)
        if decision.plan is None:
            return
        trackers = decision.trackers
        self.trackers["B"], self.t_mode, self._cycle_plan = trackers["B"], t, decision.plan
        if "F" in trackers:
            self._cycle_f, self._expected_a = trackers["F"], trackers["A"]
            self._a_plan = decision.plan
        self.release_due += decision.later
        for name in ("F", "A") if "F" in trackers else ():
            self.cycle_end += decision.plan.durations[name] - current.durations[name]
        self.cycle_end += decision.later

    def _replan_pushed_a(self, event: Event) -> None:
        """Phase A re-planned from the state after a push (or its unplanned flight's
        touchdown): to x_eq at rest as after the touchdown, as long as :meth:`_longest_a`."""
        self._track_replanned_a(event.t, _post_impact(event), self._longest_a(event.t))

    def _longest_a(self, t: float) -> float:
        """The longest phase A from t [s]: :data:`_PUSHED_A_LONGEST` planned phase A
        durations, ending before the cycle's longest rest (:data:`_REST_LONGEST`)."""
        period = sum(self.plan.durations.values())
        longest = self.cycle_end + (_REST_LONGEST - 1.0) * period - t - _REST_MIN
        return min(_PUSHED_A_LONGEST * self._expected_a.duration, longest)

    def _track_replanned_a(self, t: float, x: np.ndarray, latest: float) -> None:
        """Phase A re-planned from x at t [s] and tracked from t
        (:meth:`pinhop.gait.replanning.Replanning.phase_a`), lasting at most ``latest`` [s],
        then as long as a pushed phase A (:meth:`_longest_a`)."""
        longest = max(latest, self._longest_a(t))
        decision = self.replanning.phase_a(x, latest, longest, self._a_plan)
        self._notes(t, decision.notes)
        if decision.plan is not None:
            self.trackers["A"], self.t_mode = decision.trackers["A"], t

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
        identification = self.identification
        if mode == "B" and identification is not None:
            identification.record.stance(t, x, tau)
            if identification.stance_due and identification.record.stance_time >= IDENTIFY_STANCE:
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
        if self.identification is not None:
            self.identification.record.flight(t, state[0])
            if self.identification.record.flight_time >= IDENTIFY_FLIGHT:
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


def _post_impact(event: Event) -> np.ndarray:
    """x = (theta, theta_dot) after an impulsive event (a touchdown, a push)."""
    v_plus = event.info["v_plus"]
    return np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
