"""The gait's controller: the mode machine of the planned cycle and its torque tick
(:mod:`pinhop.gait` describes it). Its collaborators decide, it applies: the identification
(:class:`pinhop.gait.identification.Identification`) returns a robot and its plan, the
re-planning (:class:`pinhop.gait.replanning.Replanning`) a plan with its trackers; its stops
are declared by its schedule (:mod:`pinhop.gait.schedule`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial

import numpy as np

from pinhop.control.landing import LandingClock
from pinhop.control.tracking import LQRWeights
from pinhop.gait.identification import Identification, Identified
from pinhop.gait.jobs import Jobs, Latency, Now
from pinhop.gait.misses import Misses
from pinhop.gait.parts import Parts, identified
from pinhop.gait.replanning import Decision, FlightClock, Followed, near
from pinhop.gait.tuning import (
    _DEFAULT_WEIGHTS,
    _FLIGHT_CHECKS,
    _PUSHED_A_LONGEST,
    _RELEASE_GRACE,
    _REST_LONGEST,
    _REST_MIN,
    IDENTIFY_FLIGHT,
    IDENTIFY_STANCE,
)
from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import Acrobot, AcrobotParams
from pinhop.sim.trajectory import Event

__all__ = ["GaitController"]


class GaitController:
    """The tracking controller of the planned cycle (module docstring).

    Args:
        model: the robot the controller believes in (the plan's robot).
        plan: the gait plan.
        weights: LQR weights per mode ("B", "F", "A", "rest").
        dt: grid of the gains [s].
        identify: identify the robot from the first phase B and flight and, if it is not the
            model, re-plan the gait on it (:class:`pinhop.gait.identification.Identification`).
        latency: how long its re-plans take on the simulated clock (:mod:`pinhop.gait.jobs`;
            default ``none``).
    """

    def __init__(
        self,
        model: Acrobot,
        plan: GaitPlan,
        weights: dict[str, LQRWeights] | None = None,
        dt: float = 1e-3,
        identify: bool = True,
        latency: Latency | None = None,
    ) -> None:
        self._weights = {**_DEFAULT_WEIGHTS, **(weights or {})}
        self._dt = dt
        self.jobs = Jobs(latency or Latency(), dt, self._miss)
        self._install(Parts.build(model, plan, self._weights, dt))
        self.mode, self.t_mode = "rest", 0.0
        self._flight_start = 0.0
        self._foot_liftoff = np.zeros(2)
        self._flight_checks: list[float] = []
        self.cycle_end = sum(plan.durations.values())
        self.release_due = plan.durations["B"]  # the current cycle's torque step is due [s]
        self.misses = Misses()
        self.log: list[tuple[float, str]] = []
        self.touchdown_t: float | None = None  # the current cycle's planned touchdown [s]
        self.release_t: float | None = None  # the current cycle's torque step [s]
        # the identification, with the motion it records, until it is done (None then)
        self.identification = Identification(plan.settings) if identify else None
        self.identified: AcrobotParams | None = None  # the model adopted from the record
        self._interrupted: tuple[str, float] | None = None  # (mode, its t_mode) of a push

    def _install(self, parts: Parts) -> None:
        """Everything that depends on the model and its plan, and the cycle's state reset to
        the plan's."""
        self.model, self.plan = parts.model, parts.plan
        self.tracking, self.rest = parts.tracking, parts.tracking.rest
        self._nominal_a, self._nominal_b = parts.phase_a, parts.phase_b
        self._nominal_f = parts.flight
        self.trackers = {"B": parts.phase_b, "F": parts.flight, "A": parts.phase_a}
        self.replanning, self.qp, self.retouch = parts.replanning, parts.qp, parts.retouch
        # this cycle's plan (the nominal one, or a phase B re-plan's) and its flight's tracker
        self._cycle_plan, self._cycle_f = parts.plan, parts.flight
        self._a_plan = parts.plan  # the plan whose phase A a phase A re-plan starts from
        self._expected_a = parts.phase_a  # phase A as planned for this cycle's touchdown
        self._retouch_ground = 0.0  # [m] the ground under an unplanned flight's take-off foot
        self._landing = LandingClock(parts.model, parts.plan, 0.0)
        self._flight_plan = parts.plan
        # a flight re-plan leaves the plan's shortest rest, as the cycle plan does (a longer
        # phase A is cheaper, and a re-plan would otherwise trade the landing for it)
        self._rest_min = parts.plan.settings.durations["rest"][0]

    def _enter(self, t: float, mode: str) -> None:
        self.mode, self.t_mode = mode, t
        self.log.append((t, mode))
        self.jobs.cancel(t, mode)

    def start_cycle(self, t: float) -> None:
        """Phase B begins at t [s]; the cycle ends at t + the plan's cycle time."""
        self._enter(t, "B")
        self.trackers["B"], self._cycle_f = self._nominal_b, self._nominal_f
        self._cycle_plan = self.plan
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
    def deadline(self) -> float:
        """The controller's next deadline in phase B [s]: just after its identification's tick
        (:attr:`identification_due`) or a job's delivery tick, whose result may move the
        release; inf if none."""
        delivery = self.jobs.next_delivery + 0.5 * self._dt if self.mode == "B" else math.inf
        return min(self.identification_due, delivery)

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
        self.misses.record(t, self.mode, self.log[-1][0] if self.log else -math.inf, what)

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
        self.trackers["F"], self._flight_plan = self._cycle_f, self._cycle_plan
        self._flight_start = event.t
        self._landing = LandingClock(self.model, self._cycle_plan, self._foot_liftoff[1])
        self._replan_flight((event.t, event.q, event.v), self._cycle_f.x_ref[0], None)

    def _replan_flight(self, now: Now, reference: np.ndarray, torque: float | None) -> None:
        """The rest of the flight and phase A re-planned, a job, from the state measured
        ``now`` (:meth:`pinhop.gait.replanning.Replanning.flight_from`) when it is off
        ``reference`` (the tracked flight's state) by more than :data:`REPLAN_THRESHOLD`.
        ``torque``: the torque now, None at the lift-off."""
        t, q, v = now
        if near(_x(now), reference):
            return
        self.jobs.start(
            "flight_replan", now, "F",
            partial(self.replanning.flight_from, self._clock(), t, q, v, torque, False),
            partial(self._apply_flight, t),
        )  # fmt: skip

    def _apply_flight(self, t: float, decision: Decision, _: Now | None = None) -> bool:
        """Track a flight re-plan started at t [s] (its clock starts there)."""
        self._notes(t, decision.notes)
        if decision.plan is None:
            return False
        self.trackers["F"], self._expected_a = decision.trackers["F"], decision.trackers["A"]
        self._flight_plan, self._flight_start = decision.plan, t
        self._landing = LandingClock(self.model, decision.plan, self._foot_liftoff[1])
        self._a_plan = decision.plan
        return True

    def _notes(self, t: float, notes: tuple[str, ...]) -> None:
        for what in notes:
            self._miss(t, what)

    def _identification_work(
        self, fit: Callable[[Acrobot, GaitPlan], Identified]
    ) -> Callable[[], tuple[Identified, Parts | None]]:
        return partial(identified, fit, self.model, self.plan, self._weights, self._dt)

    def _adopt(self, t: float, identified: Identified, parts: Parts | None) -> bool:
        """Every controller part rebuilt on the robot identified at t [s] (False if none)."""
        if parts is None or identified.robot is None:
            self._notes(t, identified.notes)
            return False
        self._install(parts)
        self.identified = identified.robot.params
        self._notes(t, identified.notes)
        return True

    def _identify_stance(self, now: Now) -> None:
        """After :data:`IDENTIFY_STANCE` of the first phase B, a job: phase B's robot
        identified (:meth:`pinhop.gait.identification.Identification.stance`) and, once
        adopted, the rest of phase B re-planned on it from the state then."""
        assert self.identification is not None  # called while identifying
        self.jobs.start(
            "stance_identification", now, "B",
            self._identification_work(self.identification.stance),
            partial(self._adopt_stance, now[0]),
        )  # fmt: skip

    def _adopt_stance(self, t: float, result: tuple[Identified, Parts | None], now: Now) -> bool:
        if not self._adopt(t, *result):
            return False
        self.release_due = self.t_mode + self.plan.durations["B"]
        self.cycle_end = self.t_mode + sum(self.plan.durations.values())
        self._replan_b(now, now[0] - self.t_mode)
        return True

    def _identify(self, now: Now) -> None:
        """After :data:`IDENTIFY_FLIGHT` of the first flight, a job: the robot identified
        (:meth:`pinhop.gait.identification.Identification.flight`; the identification ends)
        and, once adopted, the rest of this flight re-planned with phase A on it from the
        state then (:meth:`pinhop.gait.replanning.Replanning.identified_flight`)."""
        identification, self.identification = self.identification, None
        assert identification is not None  # called while identifying
        self.jobs.start(
            "flight_identification", now, "F",
            self._identification_work(identification.flight),
            partial(self._adopt_flight, now[0]),
        )  # fmt: skip

    def _adopt_flight(self, t: float, result: tuple[Identified, Parts | None], now: Now) -> bool:
        torque = self._tracked_torque(now[0], (now[1].tolist(), now[2].tolist()))
        launched = self._flight_plan
        if not self._adopt(t, *result):
            return False
        t_now, q, v = now
        self.jobs.start(
            "flight_replan", now, "F",
            partial(self.replanning.identified_flight, self._clock(launched), t_now, q, v, torque),
            partial(self._apply_identified_flight, t_now),
        )  # fmt: skip
        return True

    def _apply_identified_flight(
        self, t: float, result: tuple[Followed | None, Decision], _: Now
    ) -> bool:
        followed, decision = result
        if followed is not None:
            plan, self.trackers["F"], self._expected_a, self._landing = followed
            self._flight_plan = self._a_plan = plan
        return self._apply_flight(t, decision)

    def _clock(self, launched: GaitPlan | None = None) -> FlightClock:
        """The tracked flight's clock (flying ``launched``, default the tracked plan)."""
        return FlightClock(
            launched or self._flight_plan, self._landing, self._flight_start,
            self._foot_liftoff, self.t_mode, self.cycle_end, self._rest_min,
        )  # fmt: skip

    def _tracked_torque(self, t: float, state: tuple[list[float], list[float]]) -> float:
        """The tracked flight's TVLQR torque at t [s] in ``state`` = (q, v) as lists, on its
        path re-timed by the landing clock."""
        x = (state[0][2], state[0][3], state[1][2], state[1][3])
        s_ref, rate = self._landing.progress(t - self._flight_start, *state)
        return self.trackers["F"].torque(s_ref, x, rate)

    def _replan_phase_a(self, event: Event) -> None:
        """Phase A re-planned from the post-impact state when it is off the planned phase A's
        start by more than :data:`REPLAN_THRESHOLD`; the planned phase A (the nominal one, or
        the flight re-plan's), with its feedback, near the plan or if the re-plan fails."""
        self.trackers["A"] = self._expected_a
        if near(_x(_after(event)), self._expected_a.x_ref[0]):
            return
        self._track_replanned_a(_after(event), self.cycle_end - event.t - _REST_MIN)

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
        elapsed = event.t - self.t_mode
        if not near(_x(_after(event)), self.trackers["B"].reference(elapsed)[0]):
            self._replan_b(_after(event), elapsed)

    def _replan_b(self, now: Now, elapsed: float) -> None:
        """The rest of phase B re-planned, a job, from the state measured ``now``, ``elapsed``
        [s] into phase B (:meth:`pinhop.gait.replanning.Replanning.
        phase_b`): the release moved as it says, the cycle as much shorter or longer."""
        t, current = now[0], self._cycle_plan
        self.jobs.start(
            "phase_b_replan", now, "B",
            partial(self.replanning.phase_b, t, _x(now), self.release_due, current, elapsed),
            partial(self._apply_b, t, current),
        )  # fmt: skip

    def _apply_b(self, t: float, current: GaitPlan, decision: Decision, _: Now) -> bool:
        """Track a phase B re-plan of ``current`` started at t [s] (its clock starts there)."""
        self._notes(t, decision.notes)
        if decision.plan is None:
            return False
        trackers = decision.trackers
        self.trackers["B"], self.t_mode, self._cycle_plan = trackers["B"], t, decision.plan
        if "F" in trackers:
            self._cycle_f, self._expected_a = trackers["F"], trackers["A"]
            self._a_plan = decision.plan
        self.release_due += decision.later
        for name in ("F", "A") if "F" in trackers else ():
            self.cycle_end += decision.plan.durations[name] - current.durations[name]
        self.cycle_end += decision.later
        return True

    def _replan_pushed_a(self, event: Event) -> None:
        """Phase A re-planned from the state after a push (or its unplanned flight's
        touchdown): to x_eq at rest as after the touchdown, as long as :meth:`_longest_a`."""
        self._track_replanned_a(_after(event), self._longest_a(event.t))

    def _longest_a(self, t: float) -> float:
        """The longest phase A from t [s]: :data:`_PUSHED_A_LONGEST` planned phase A
        durations, ending before the cycle's longest rest (:data:`_REST_LONGEST`)."""
        period = sum(self.plan.durations.values())
        longest = self.cycle_end + (_REST_LONGEST - 1.0) * period - t - _REST_MIN
        return min(_PUSHED_A_LONGEST * self._expected_a.duration, longest)

    def _track_replanned_a(self, now: Now, latest: float) -> None:
        """Phase A re-planned, a job, from the state measured ``now`` and tracked from then
        (:meth:`pinhop.gait.replanning.Replanning.phase_a`), lasting at most ``latest`` [s],
        then as long as a pushed phase A (:meth:`_longest_a`)."""
        t, longest = now[0], max(latest, self._longest_a(now[0]))
        self.jobs.start(
            "phase_a_replan", now, "A",
            partial(self.replanning.phase_a, _x(now), latest, longest, self._a_plan),
            partial(self._apply_a, t),
        )  # fmt: skip

    def _apply_a(self, t: float, decision: Decision, _: Now) -> bool:
        """Track a phase A re-plan started at t [s] (its clock starts there)."""
        self._notes(t, decision.notes)
        if decision.plan is None:
            return False
        self.trackers["A"], self.t_mode = decision.trackers["A"], t
        return True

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
        if t >= self.jobs.next_delivery - 1e-12:
            self.jobs.deliver((t, q, v))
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
                self._identify_stance((t, q, v))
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
                self._identify((t, q, v))
                flight = self.trackers["F"]
        if self._flight_checks and t >= self._flight_checks[0]:
            self._flight_checks.pop(0)
            s_ref, rate = self._landing.progress(t - self._flight_start, *state)
            reference, _, _ = flight.reference(s_ref)
            reference[2:] *= rate
            self._replan_flight((t, q, v), reference, flight.torque(s_ref, x, rate))
            flight = self.trackers["F"]
        return self._tracked_torque(t, state)

    def _clip(self, tau: float) -> float:
        limit = self.model.torque_limit
        return limit if tau > limit else -limit if tau < -limit else tau

    def _through_qp(
        self, t: float, state: tuple[list[float], list[float]], desired: float
    ) -> float:
        """The stance QP's torque nearest to ``desired`` that keeps the contact (eq. (6)) at
        the state (q, v) as lists, or its fallback (a miss)."""
        tau, missed = self.qp.guarded_torque(*state, desired)
        if missed is not None:
            self._miss(t, missed)
        return tau


def _x(now: Now) -> np.ndarray:
    """x = (theta, theta_dot) of a measurement (t, q, v)."""
    _, q, v = now
    return np.array([q[2], q[3], v[2], v[3]])


def _after(event: Event) -> Now:
    """(t, q, v) after an impulsive event (a touchdown, a push)."""
    return event.t, event.q, event.info["v_plus"]
