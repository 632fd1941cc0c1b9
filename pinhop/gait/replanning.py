"""The gait's re-planning, a collaborator of the controller: the flight re-planned from the
measured launch, phase A from a touchdown off the plan or after a push, phase B after a push,
each taking what the controller measured and returning a :class:`Decision` (the plan, the
trackers built on it, the misses it records), never touching the controller
(:class:`pinhop.gait.controller.GaitController` applies what it decides).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from pinhop.contact.pinned import PinnedStance
from pinhop.control.landing import LandingClock
from pinhop.control.tracking import LQRWeights, PhaseTracker, RestBalance
from pinhop.errors import PlanningError
from pinhop.gait.tuning import PHASE_A_MARGINS, PUSHED_B_SHIFT, QP_FRICTION, REPLAN_THRESHOLD
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.replan import (
    LEAST_LEFT,
    FlightReplanner,
    PhaseAReplanner,
    PhaseBReplanner,
    TailReplanner,
)
from pinhop.robot.model import Acrobot
from pinhop.robot.symbolic import SymbolicAcrobot

__all__ = ["Decision", "FlightClock", "Followed", "Replanning", "Tracking", "near"]


def near(
    x: np.ndarray, reference: np.ndarray, threshold: tuple[float, float] = REPLAN_THRESHOLD
) -> bool:
    """x = (theta, theta_dot) within ``threshold`` (angles [rad], rates [rad/s]) of
    ``reference``."""
    off = np.abs(x - reference)
    return bool(np.all(off[:2] <= threshold[0]) and np.all(off[2:] <= threshold[1]))


class Tracking:
    """The time-varying LQR trackers of a plan's phases on the model (phase A ends in the
    rest's cost), and the rest's balance, with the gait's weights per mode and gain grid dt."""

    def __init__(
        self, model: Acrobot, plan: GaitPlan, weights: dict[str, LQRWeights], dt: float
    ) -> None:
        self.model, self.weights, self.dt = model, weights, dt
        self.symbolic = SymbolicAcrobot(model)
        self.rest = RestBalance(plan, self.symbolic, weights["rest"], dt)

    def phase(self, plan: GaitPlan, name: str) -> PhaseTracker:
        """The TVLQR along phase ``name`` of ``plan`` (raises PlanningError if its feedback
        cannot follow it)."""
        terminal = self.rest.cost if name == "A" else None
        return PhaseTracker(
            plan, self.model, self.symbolic, name, self.weights[name], self.dt, terminal
        )


@dataclass(frozen=True)
class Decision:
    """What a re-plan decided: ``plan`` (None: the tracked phases go on), the ``trackers``
    built on it by phase name, the ``notes`` to record as misses, and for phase B the
    release ``later`` than it was due [s]."""

    plan: GaitPlan | None
    trackers: dict[str, PhaseTracker] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    later: float = 0.0


@dataclass(frozen=True)
class FlightClock:
    """Where the tracked flight is: the plan it flies (``launched``), its landing clock, its
    lift-off [s] and the foot there, the current mode's start [s], the cycle's end [s] and the
    least rest [s] a re-plan leaves (the plan's shortest: a longer phase A is cheaper, and a
    re-plan would otherwise trade the landing for it)."""

    launched: GaitPlan
    landing: LandingClock
    liftoff: float
    foot: np.ndarray
    t_mode: float
    cycle_end: float
    rest_min: float


Followed = tuple[GaitPlan, PhaseTracker, PhaseTracker, LandingClock]
"""A flight the feedback can follow: its plan, the trackers of its flight and phase A, its
landing clock."""


class Replanning:
    """The re-planners of one model and its plan, with the trackers they build on a re-plan.

    Args:
        model: the robot the controller believes in.
        plan: the gait plan.
        tracking: the trackers' builder on the model.
        lambda_min: the stance QP's least normal force [N] (a re-planned phase A must keep it).
    """

    def __init__(
        self, model: Acrobot, plan: GaitPlan, tracking: Tracking, lambda_min: float
    ) -> None:
        self.model, self.plan, self.tracking = model, plan, tracking
        self._lambda_min = lambda_min
        self._b = PhaseBReplanner(model, plan)
        self._tail = TailReplanner(model, plan)
        self._flight = FlightReplanner(model, plan)
        self._stance = PinnedStance(model)

    def flight(
        self,
        x: np.ndarray,
        com: np.ndarray,
        com_velocity: np.ndarray,
        latest: float,
        launched: GaitPlan,
        elapsed: float,
        t_phase: float,
        torque: float | None,
        may_jump: bool,
    ) -> Decision:
        """The rest of the flight and phase A re-planned together from x = (theta,
        theta_dot), the CoM ``com`` from the lift-off foot and its velocity
        (:class:`pinhop.plan.replan.FlightReplanner`), landing at most ``latest`` [s] from
        now, ``elapsed`` [s] along the flight ``launched`` and ``t_phase`` [s] after the
        lift-off: a plant that is not the model launches with another CoM velocity and L,
        and lands in the nominal touchdown posture with post-impact rates from which no
        phase A exists (m2 + 5 %: +0.53 rad/s in theta1dot), and its flight is not the
        model's. ``torque``: the torque now (a re-plan in flight continues it), None at the
        lift-off; ``may_jump``: if no re-plan continues it, one that lets it jump now (a
        miss). A failed re-plan keeps the tracked flight (a miss)."""
        args = (x, com, com_velocity, latest, launched, elapsed)
        notes: list[str] = []
        replanned = self._flight.replan(*args, t_phase, torque)
        if replanned is None and may_jump and torque is not None:
            replanned = self._flight.replan(*args, t_phase, None)
            if replanned is not None:
                notes.append(f"flight re-planned with the torque jumping from {torque:.2f} N m")
        if replanned is None:
            failed = "flight re-plan failed; the tracked flight is kept"
            return Decision(None, notes=(*notes, failed))
        try:
            trackers = {name: self.tracking.phase(replanned, name) for name in ("F", "A")}
        except PlanningError as error:
            return Decision(None, notes=(*notes, f"{error}; the tracked flight is kept"))
        return Decision(replanned, trackers, tuple(notes))

    def flight_from(
        self,
        clock: FlightClock,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        torque: float | None,
        may_jump: bool,
    ) -> Decision:
        """:meth:`flight` from the state (q, v) measured at t [s] along the tracked flight
        ``clock``, landing before the cycle's end with its least rest."""
        model, landing = self.model, clock.landing
        x = np.array([q[2], q[3], v[2], v[3]])
        latest = clock.cycle_end - t - landing.remaining(q, v) - clock.rest_min
        com = model.com(q) - clock.foot
        elapsed = landing.progress(t - clock.liftoff, q, v)[0]
        return self.flight(
            x, com, model.com_velocity(q, v), latest, clock.launched, elapsed,
            t - clock.t_mode, torque, may_jump,
        )  # fmt: skip

    def identified_flight(
        self, clock: FlightClock, t: float, q: np.ndarray, v: np.ndarray, torque: float
    ) -> tuple[Followed | None, Decision]:
        """The rest of the flight re-planned on this (the identified) robot from (q, v) at t
        [s], warm-started from the flight ``clock`` launched, else from this robot's own plan
        (each alone failed on some plants); it may need another torque than ``torque``, the
        flight's now, and may let it jump. Returns the last flight whose feedback can follow it
        (None if none) and the re-plan's decision, the notes of every attempt in turn."""
        notes: list[str] = []
        followed = None
        for start in (clock.launched, self.plan):
            try:
                flight, phase_a = self.tracking.phase(start, "F"), self.tracking.phase(start, "A")
            except PlanningError:
                continue
            landing = LandingClock(self.model, start, clock.foot[1])
            followed = (start, flight, phase_a, landing)
            decision = self.flight_from(
                replace(clock, launched=start, landing=landing), t, q, v, torque, True
            )
            notes += decision.notes
            if decision.plan is not None:
                return followed, replace(decision, notes=tuple(notes))
        return followed, Decision(None, notes=tuple(notes))

    def phase_a(self, x: np.ndarray, latest: float, longest: float, start: GaitPlan) -> Decision:
        """Phase A re-planned from x = (theta, theta_dot) from ``start``'s phase A: the first
        re-plan that converges and that the stance QP can follow (:meth:`trackable`), with the
        margins of :data:`PHASE_A_MARGINS` in turn, each lasting at most ``latest`` [s], then
        ``longest`` [s]. One that gives up a margin of the plan's or the cycle's time is a
        miss; if none is found the tracked phase A goes on (a miss)."""
        planned = start.settings
        for normal, clearance in PHASE_A_MARGINS:
            settings = replace(
                planned,
                normal_force_margin=planned.normal_force_margin if normal is None else normal,
                clearance=planned.clearance if clearance is None else clearance,
            )
            replanner = PhaseAReplanner(self.model, start, settings)
            for duration in dict.fromkeys((latest, longest)):
                replanned = replanner.replan(x, duration)
                if replanned is None:
                    continue
                try:
                    tracker = self.tracking.phase(replanned, "A")
                except PlanningError:
                    continue
                if not self.trackable(tracker):
                    continue
                given_up = [f"clearance {clearance} m"] if clearance is not None else []
                given_up += [f"up to {duration:.2f} s"] if duration > latest else []
                notes = (f"phase A re-planned with {', '.join(given_up)}",) if given_up else ()
                return Decision(replanned, {"A": tracker}, notes)
        return Decision(None, notes=("phase A re-plan failed; the tracked phase A goes on",))

    def phase_b(
        self, t: float, x: np.ndarray, due: float, current: GaitPlan, elapsed: float
    ) -> Decision:
        """The rest of phase B re-planned from x = (theta, theta_dot) at t [s], ``elapsed``
        [s] into phase B of ``current``, its release due at ``due`` [s]: first to the
        release state (:class:`pinhop.plan.replan.PhaseBReplanner`), else with the release,
        the flight and phase A (:class:`pinhop.plan.replan.TailReplanner`; phase A as long as
        planned), releasing up to :data:`PUSHED_B_SHIFT` earlier or later than due. If both
        fail (a miss) the tracked phase B goes on."""
        left = due - t
        shortest, longest = max(left - PUSHED_B_SHIFT, LEAST_LEFT), left + PUSHED_B_SHIFT
        names: tuple[str, ...] = ("B",)
        replanned = self._b.replan(x, shortest, longest, current, elapsed)
        if replanned is None:
            latest, names = current.durations["A"], ("B", "F", "A")
            replanned = self._tail.replan(x, shortest, longest, latest, current, elapsed)
        otherwise = "the tracked phase B goes on"
        if replanned is None:
            return Decision(None, notes=(f"phase B re-plan failed; {otherwise}",))
        try:
            trackers = {name: self.tracking.phase(replanned, name) for name in names}
        except PlanningError as error:
            return Decision(None, notes=(f"{error}; {otherwise}",))
        later = t + trackers["B"].duration - due
        how = "to the planned lift-off" if len(names) == 1 else "with the flight and phase A"
        note = f"phase B re-planned {how}, releasing {later:+.3f} s later"
        return Decision(replanned, trackers, (note,), later)

    def trackable(self, tracker: PhaseTracker) -> bool:
        """Whether the model's closed-loop response to a re-planned phase A (the tracker's
        reference, on its 1 ms grid) keeps lam_z >= lam_min, the stance QP's cone
        (:data:`QP_FRICTION`) and the torque limit: a re-plan that uses its bounds fully can
        break them between its knots (after a 1.3 cm step down one swung link 2 through a
        torque reversal inside one 50 ms interval; the QP clipped it and the foot slipped)."""
        x, u = tracker.x_ref, tracker.u_ref
        base = np.zeros((len(u), 2))
        rows = self._stance.solve_many(np.hstack([base, x[:, :2]]), np.hstack([base, x[:, 2:]]), u)
        lam_x, lam_z = rows[:, 2], rows[:, 3]
        cone = QP_FRICTION * self.plan.command.mu * lam_z
        return bool(
            np.all(lam_z >= self._lambda_min)
            and np.all(np.abs(lam_x) <= cone)
            and np.all(np.abs(u) <= self.model.torque_limit)
        )
