"""The continuous hopping gait (paper section 5.3, Fig. 10): track the planned cycle, chain
cycles, measure each one.

A cycle is the plan's (:mod:`pinhop.plan`): phase B from rest at x_eq, the lift-off by the
plan's torque step, the flight, the touchdown impact, phase A back to x_eq, the rest; the next
cycle starts from the state the last one actually ended in (nothing is reset). The controller
(:class:`GaitController`) runs on the *model* robot and the planner's friction coefficient;
the simulator runs the *plant* on the *world* (its ground and its one mu), which the
controller is never told.

Per phase: phase B and phase A track the plan with time-varying LQR (:mod:`pinhop.control.
tracking`) through the stance QP (lam_z >= lam_min, the cone at the planner's mu, the torque
limit), phase A re-planned from a touchdown off the plan (:data:`REPLAN_THRESHOLD`); the rest
holds x_eq by LQR through the same QP; at the plan's release time the torque steps to the
flight's first torque, and the simulator's lift-off event follows (or not: a stance that still
holds after the step is recorded as a miss); the flight tracks the plan's elbow path and lands
in its posture (section 4's purpose) with its own TVLQR, the path re-timed at every tick so
that it ends at the touchdown predicted from the CoM's parabola (a launch faster or slower than
planned lands later or earlier: the posture is the plan's at the actual t_f, as section 4 asks,
not at the planned one). A lift-off off the plan (a plant that is not the model) re-plans the
flight with phase A from the measured launch (:class:`pinhop.plan.replan.FlightReplanner`: the
planned posture kept as far as a phase A to rest from there allows), and the flight is checked
against its reference at :data:`_FLIGHT_CHECKS` of it and re-planned if off (the model's flight
is not the plant's). A controller that cannot meet its purpose (an infeasible QP, a release
that does not release, a re-plan that fails) records a miss and does its best; only physical
events end a run.

A plant that is not the model is identified from the controller's own record of its motion
(:mod:`pinhop.robot.identify`: the five base parameters all the dynamics depend on) and the gait
re-planned on it: after :data:`IDENTIFY_STANCE` of the first phase B the stance's four (the
gait planned with the model's mass and a normal-force margin for its uncertainty,
:data:`MASS_PRIOR`, and the rest of phase B re-planned to its release), after
:data:`IDENTIFY_FLIGHT` of the first flight all five with the mass from the CoM's parabola (the
gait planned with the user's settings, the rest of the flight re-planned on it); each
re-plan is a miss, and a fit the model explains changes nothing.

A push (:mod:`pinhop.push`) that releases the foot in phase B, phase A or the rest starts an
*unplanned* flight (mode "unplanned", recorded as a miss), not the planned one: the elbow holds
the interrupted phase's reference angle by PD (:data:`HOLD_FREQUENCY`) unless the re-touchdown
predicted under the hold lands near the cone's edge, then takes the torque whose predicted
re-touchdown has the largest cone margin (:mod:`pinhop.control.retouch`, the ground the
take-off foot's, the plan's mu), and at its touchdown the
interrupted phase resumes from the post-impact state with the cycle clock kept: phase B and
phase A re-planned from there (also after a push the foot holds: phase B's rest to the plan's
release state, :class:`pinhop.plan.replan.PhaseBReplanner`, or with the release, the flight and
phase A, :class:`pinhop.plan.replan.TailReplanner`, released when it is due, up to
:data:`_PUSHED_B_SHIFT` earlier or later, the cycle as much shorter or longer; phase A as after
the planned flight), the rest on its balance. A push that releases the
foot at the plan's torque step is taken as the lift-off; an unplanned flight airborne at a
stage's end lands first. A rest ends only back within :data:`SETTLED` of x_eq (at most
:data:`_REST_LONGEST`), so that
the next phase B starts where it was planned from.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from pinhop.contact.pinned import PinnedStance
from pinhop.control.retouch import RetouchChooser, RetouchPredictor
from pinhop.control.tracking import LQRWeights, PhaseTracker, RestBalance
from pinhop.errors import InfeasibleError, PinhopError, PlanningError, StateError
from pinhop.plan.command import PlanSettings
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.planner import plan_gait
from pinhop.plan.replan import (
    LEAST_LEFT,
    FlightReplanner,
    PhaseAReplanner,
    PhaseBReplanner,
    TailReplanner,
)
from pinhop.plan.symbolic import SymbolicAcrobot
from pinhop.push import Push
from pinhop.qp import SolverError, StanceQP, stance_affine
from pinhop.robot.identify import BaseParameters, MotionRecord
from pinhop.robot.model import Acrobot, AcrobotParams, load_acrobot
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Event, Trajectory
from pinhop.world import World

__all__ = ["FAILURES", "CycleMetrics", "GaitController", "GaitResult", "run_gait"]

_RELEASE_GRACE = 0.02  # [s] a release that has not lifted off after this is a miss
_SAMPLE = 1e-3  # [s] dense sampling of a cycle's stance for its contact metrics
FAILURES = ("slip", "fall", "inconsistent_liftoff", "inconsistent_touchdown")
"""The physical events that end a run (a push, a lift-off or a touchdown does not)."""
_REST_MIN = 0.1  # [s] least rest a re-planned phase A leaves before the cycle's end
_FLIGHT_CHECKS = (0.3, 0.6)
"""Fractions of the planned flight after the lift-off where the flight is checked against its
reference and re-planned if off (the model's flight is not the plant's)."""
SETTLED = (math.radians(1.0), 0.1)
"""A rest is over when the state is within these of x_eq (each angle [rad], each rate [rad/s]):
a plant that is not the model balances off the model's x_eq (m2 + 5 %: 0.27 deg and 0.98 deg
off after 2.5 s of rest), so :data:`REPLAN_THRESHOLD` would hold it at rest to the cap."""
_REST_LONGEST = 1.8
"""A rest is prolonged until the state is back within :data:`SETTLED` of x_eq (the
next phase B starts from rest at x_eq), by at most until the cycle has lasted this many
planned cycle times (the campaign's rule fails a cycle longer than 2; the rest's LQR halves
an error in about 0.25 s)."""
_PUSHED_B_SHIFT = 0.5
"""[s] a phase B re-planned after a push releases at most this much earlier or later than due
(at least :data:`pinhop.plan.replan.LEAST_LEFT` after the re-plan), the cycle shortened or
prolonged as much: the pushes measured wanted 0.13-0.2 s earlier (those that slowed theta1)
to 0.5 s later."""
_AFTER_PUSH = 1e-6
"""[s] run_gait ends a phase B piece this long after a push, so that the next one runs to
the release its re-plan made due (the torque of the last tick held across the push)."""
_PUSHED_A_LONGEST = 2.0
"""A phase A re-planned after a push may last this many planned phase A durations (20 seeded
pushes in phase A: 12 survive with 1, 14 with 2; the cycle stays within _REST_LONGEST)."""
PHASE_A_MARGINS: tuple[tuple[float | None, float | None], ...] = (
    (3.0, None),
    (None, None),
    (None, 0.005),
    (None, 0.002),
)
"""The margins a phase A re-plan keeps, (normal-force margin [N], clearance [m]) with None for
the plan's, tried in turn (each first within the cycle's time, then as long as a pushed phase
A, :data:`_PUSHED_A_LONGEST`):

- lam_z at least 3 N above lam_min (the nominal phase A keeps 5 N; a re-plan that keeps only
  the plan's 1 N drove lam_z to 2 N in a fast swing of link 2 after a 1.3 cm step down, where a
  1 ms held torque moved lam_x by more than the cone's margin, and the foot slipped);
- the plan's margins;
- the elbow and tip 5 mm, then 2 mm, above the ground (a miss): after a touchdown a few degrees
  late (a 2 cm step down lands 2.6 deg late in theta1, the tip already swinging down at 3 m/s
  12 cm above the ground) no phase A keeps the plan's 2 cm; one from a 1.5 cm step down keeps
  5 mm, one from a 2 cm step down 2 mm.
"""
QP_FRICTION = 0.95
"""The stance QP keeps |lam_x| <= QP_FRICTION mu lam_z: the torque is held between ticks and lam
drifts, so an optimum on the cone itself (where a push drives it) slips before the next tick
(measured on 20 pushes in phase A: 1 of 20 survived at 1.0, 6 at 0.95, 5 at 0.9 and 0.8; the
nominal gait stays below 0.72)."""
HOLD_FREQUENCY = 30.0
"""[rad/s] natural frequency of the elbow's critically damped PD hold in an unplanned flight
(its gains scaled by the elbow's effective inertia in flight, 1 / (M^-1)_22). Measured on the
13 pushes that release the foot among 20 seeded in phase B and 20 in phase A: 1 survives with
this hold, 2 with zero torque, 1 with the flight tracker at its start (the flights last 1-30
ms; the re-touchdown's impulse, in the cone or not, decides). With the re-touchdown's choice of
torque (:class:`pinhop.control.retouch.RetouchChooser`), of the 35 pushes that release the foot
among 40 seeded in phase B and 40 in phase A, 33 re-touch inside the cone (25 with the hold
alone); the two that do not come back within 0.3 ms, before the first tick."""
IDENTIFY_FLIGHT = 0.08
"""[s] of the first flight recorded before the robot is identified (with phase B's record):
the CoM's parabola gives the total mass (:func:`pinhop.robot.identify.flight_mass`)."""
IDENTIFY_STANCE = 0.4
"""[s] of the first phase B recorded before the stance QP's robot is identified
(:meth:`GaitController._identify_stance`)."""
MASS_PRIOR = 0.1
"""The model's total mass is believed within this fraction of the plant's: a phase B on a
robot identified from the stance alone keeps lam_z this many times m g further above lam_min."""
IDENTIFY_TOLERANCE = 1e-3
"""An identified robot whose base parameters are all within this relative difference of the
model's keeps the model (the fit of the model's own motion is within 1e-5; plants 0.5-1 % off
slipped in phase B on the nominal model), or within :data:`IDENTIFY_RESIDUALS` times the
fit's relative residual, a difference the two-link model does not explain either."""
IDENTIFY_RESIDUALS = 3.0
"""On MuJoCo's soft contact and 1 cm foot sphere (a plant the pinned stance models only
approximately) the model's own robot fits 0.25 % off with a residual of 0.19 %, and
re-planning on that fit cost a phase A re-plan of 2.8 s."""
REPLAN_THRESHOLD = (math.radians(0.1), 0.02)
"""A post-impact state within these of the nominal phase A's start (each angle [rad], each
rate [rad/s]) keeps the nominal phase A: the nominal gait's touchdowns are within 0.04 deg and
0.005 rad/s, and their re-plans changed no metric while costing half the run's time."""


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
        lambda_min = 0.05 * model.weight if command.lambda_min is None else command.lambda_min
        self.qp = StanceQP(model, lambda_min=lambda_min, mu=QP_FRICTION * command.mu)
        self.retouch = RetouchChooser(RetouchPredictor(model, command.mu), HOLD_FREQUENCY)
        self._retouch_ground = 0.0  # [m] the ground under an unplanned flight's take-off foot
        self._stance = PinnedStance(model)
        self._landing = _LandingClock(model, plan, 0.0)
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
        self._landing = _LandingClock(self.model, self._cycle_plan, self._foot_liftoff[1])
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
        """The rest of the flight and phase A re-planned together from the state at t
        (:class:`pinhop.plan.replan.FlightReplanner`) when it is off ``reference`` (the
        tracked flight's state now) by more than :data:`REPLAN_THRESHOLD`: a plant that is
        not the model launches with another CoM velocity and L, and lands in the nominal
        touchdown posture with post-impact rates from which no phase A exists (m2 + 5 %:
        +0.53 rad/s in theta1dot), and its flight is not the model's. Near the reference, or
        if the re-plan fails (a miss), the tracked flight is kept; no reference: always
        re-planned. ``torque``: the torque now, after the lift-off (a re-plan in flight
        continues it); None at the lift-off. ``may_jump``: if no re-plan continues the
        torque, one that lets it jump now (a miss). True if re-planned."""
        model = self.model
        x = np.array([q[2], q[3], v[2], v[3]])
        if reference is not None and _near(x, reference):
            return False
        latest = self.cycle_end - t - self._landing.remaining(q, v) - self._rest_min
        com = model.com(q) - self._foot_liftoff
        elapsed = self._landing.progress(t - self._flight_start, q, v)[0]
        args = (x, com, model.com_velocity(q, v), latest, self._flight_plan, elapsed)
        replanned = self._flight_replanner.replan(*args, t - self.t_mode, torque)
        if replanned is None and may_jump and torque is not None:
            replanned = self._flight_replanner.replan(*args, t - self.t_mode, None)
            if replanned is not None:
                self._miss(t, f"flight re-planned with the torque jumping from {torque:.2f} N m")
        if replanned is None:
            self._miss(t, "flight re-plan failed; the tracked flight is kept")
            return False
        try:
            flight = self._tracker(replanned, "F")
            expected_a = self._tracker(replanned, "A")
        except PlanningError as error:
            self._miss(t, f"{error}; the tracked flight is kept")
            return False
        self.trackers["F"], self._expected_a = flight, expected_a
        self._flight_plan, self._flight_start = replanned, t
        self._landing = _LandingClock(model, replanned, self._foot_liftoff[1])
        self._a_plan = replanned
        return True

    def _identify_stance(self, t: float, x: tuple[float, float, float, float]) -> None:
        """Phase B on the robot identified from its record so far, with the model's total
        mass (the pinned stance does not tell it; :mod:`pinhop.robot.identify`): the gait planned
        for it with lam_z :data:`MASS_PRIOR` m g further above lam_min (lam_z - m g is the
        stance's four base parameters'), every controller rebuilt on it, and the rest of phase
        B re-planned from x at t [s] to its release state (:meth:`_replan_b`). The nominal
        plan's phase B comes within 1.1 N of lam_min at 0.7 s, where a plant with e1 + 3 %
        and e2 + 6 % slipped (its lam_z 1.1 N below the model's). Kept within
        :data:`IDENTIFY_TOLERANCE` of the model, or if the record identifies nothing (a
        miss)."""
        assert self._record is not None  # called while recording
        self._stance_due = False
        model = self.model
        mass = model.params.m1 + model.params.m2
        try:
            base = self._record.stance_base(model.params.l1, model.g, mass)
            if self._explained(base, self._record):
                return
            robot = load_acrobot(params=base.params(model.params))
        except PinhopError as error:
            self._miss(t, f"stance identification: {error}; the model is kept")
            return
        margin = self._settings.normal_force_margin + MASS_PRIOR * mass * model.g
        cautious = replace(self._settings, normal_force_margin=margin)
        if not self._adopt(t, robot, cautious, f"phase B's stance ({base}, m the model's)"):
            return
        self._cautious = True
        self.release_due = self.t_mode + self.plan.durations["B"]
        self.cycle_end = self.t_mode + sum(self.plan.durations.values())
        self._replan_b(t, np.array(x), t - self.t_mode)

    def _explained(self, base: BaseParameters, record: MotionRecord) -> bool:
        """Whether the model explains the fit ``base`` of ``record`` (:data:`IDENTIFY_
        TOLERANCE`, :data:`IDENTIFY_RESIDUALS`)."""
        tolerance = max(IDENTIFY_TOLERANCE, IDENTIFY_RESIDUALS * record.stance_residual)
        return base.difference(BaseParameters.of(self.model.params)) <= tolerance

    def _adopt(self, t: float, robot: Acrobot, settings: PlanSettings, what: str) -> bool:
        """The gait planned for ``robot`` (the plan's command, ``settings``) and every
        controller rebuilt on it (a miss naming ``what`` was identified); False (a miss) if
        no gait is planned for it."""
        try:
            plan = plan_gait(robot, self.plan.command, settings, diagnose=False)
        except PinhopError as error:
            self._miss(t, f"identified {what}: {error}; the model is kept")
            return False
        self._build(robot, plan)
        self.identified = robot.params
        self._miss(t, f"identified {what} from the motion; the gait re-planned on it")
        return True

    def _identify(self, t: float, q: np.ndarray, v: np.ndarray, torque: float) -> None:
        """The robot identified from the record of phase B and the flight so far
        (:mod:`pinhop.robot.identify`); unless the model explains it (:meth:`_explained`; a model
        identified from the stance alone never does), the gait is re-planned for it
        (:func:`pinhop.plan.plan_gait`, the same command and settings), every controller
        rebuilt on it, and the rest of this flight re-planned with phase A on it from the
        state now (a miss). A record that identifies nothing, or a robot no gait is planned
        for, keeps the model (a miss). ``torque``: the flight's torque now."""
        record, self._record = self._record, None
        assert record is not None  # identify is called while recording
        model = self.model
        try:
            base = record.base(model.params.l1, model.g)
            if self._explained(base, record) and not self._cautious:
                return
            robot = load_acrobot(params=base.params(model.params))
        except PinhopError as error:
            self._miss(t, f"identification: {error}; the model is kept")
            return
        launched = self._flight_plan
        if not self._adopt(t, robot, self._settings, f"{base}"):
            return
        self._cautious = False
        # the rest of the flight re-planned on the identified robot, warm-started from the
        # flight launched, else from the identified robot's own plan (each alone failed on
        # some plants); it may need another torque now than the model's
        for start in (launched, self.plan):
            if self._track_flight(start) and self._replan_flight(
                t, q, v, None, torque, may_jump=True
            ):
                return

    def _track_flight(self, plan: GaitPlan) -> bool:
        """Track the flight and phase A of ``plan`` on the model (False if its feedback
        cannot follow them)."""
        try:
            flight, expected_a = self._tracker(plan, "F"), self._tracker(plan, "A")
        except PlanningError:
            return False
        self.trackers["F"], self._expected_a = flight, expected_a
        self._flight_plan, self._a_plan = plan, plan
        self._landing = _LandingClock(self.model, plan, self._foot_liftoff[1])
        return True

    def _tracker(self, plan: GaitPlan, name: str) -> PhaseTracker:
        """The TVLQR along phase ``name`` of ``plan`` (phase A ends in the rest's cost)."""
        terminal = self.rest.cost if name == "A" else None
        return PhaseTracker(
            plan, self.model, self._symbolic, name, self._weights[name], self._dt, terminal
        )

    def _replan_phase_a(self, event: Event) -> None:
        """Phase A re-planned from the post-impact state (:mod:`pinhop.plan.replan`) when it
        is off the planned phase A's start by more than :data:`REPLAN_THRESHOLD`; the
        planned phase A (the nominal one, or the flight re-plan's), with its feedback, near
        the plan or if the re-plan fails."""
        v_plus = event.info["v_plus"]
        x = np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
        self.trackers["A"] = self._expected_a
        if _near(x, self._expected_a.x_ref[0]):
            return
        latest = self.cycle_end - event.t - _REST_MIN
        self._track_replanned_a(event.t, x, latest)

    def _off_plan(self, event: Event) -> bool:
        """Handle an event the plan does not have (True if handled): a push that releases
        the foot (at the torque step, taken as the lift-off), a lift-off outside the release
        (an unplanned flight begins), the touchdown of an unplanned flight (the interrupted
        phase resumes), a push the foot holds in phase A (phase A re-planned)."""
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
        post-impact state (module docstring)."""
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
        unplanned flight's touchdown) at event.t, when it is off the tracked reference by
        more than :data:`REPLAN_THRESHOLD`: phase B's TVLQR otherwise lets a pushed theta1
        drift (0.008 -> 0.117 rad by the release), and the torque step does not release
        cleanly. First to this cycle's release state (:class:`pinhop.plan.replan.
        PhaseBReplanner`), else with the release, the flight and phase A
        (:class:`pinhop.plan.replan.TailReplanner`; phase A as long as planned), releasing up
        to :data:`_PUSHED_B_SHIFT` earlier or later than due, the cycle as much shorter or
        longer. If both fail (a miss) the tracked phase B goes on."""
        v_plus = event.info["v_plus"]
        x = np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
        elapsed = event.t - self.t_mode
        if not _near(x, self.trackers["B"].reference(elapsed)[0]):
            self._replan_b(event.t, x, elapsed)

    def _replan_b(self, t: float, x: np.ndarray, elapsed: float) -> None:
        """The rest of phase B re-planned from x = (theta, theta_dot) at t [s], ``elapsed``
        [s] into phase B (:meth:`_replan_pushed_b`)."""
        left, current = self.release_due - t, self._cycle_plan
        shortest, longest = max(left - _PUSHED_B_SHIFT, LEAST_LEFT), left + _PUSHED_B_SHIFT
        names: tuple[str, ...] = ("B",)
        replanned = self._b_replanner.replan(x, shortest, longest, current, elapsed)
        if replanned is None:
            latest, names = current.durations["A"], ("B", "F", "A")
            tail = self._tail_replanner
            replanned = tail.replan(x, shortest, longest, latest, current, elapsed)
        otherwise = "the tracked phase B goes on"
        if replanned is None:
            self._miss(t, f"phase B re-plan failed; {otherwise}")
            return
        try:
            trackers = {name: self._tracker(replanned, name) for name in names}
        except PlanningError as error:
            self._miss(t, f"{error}; {otherwise}")
            return
        later = t + trackers["B"].duration - self.release_due
        how = "to the planned lift-off" if len(names) == 1 else "with the flight and phase A"
        self._miss(t, f"phase B re-planned {how}, releasing {later:+.3f} s later")
        self.trackers["B"], self.t_mode, self._cycle_plan = trackers["B"], t, replanned
        if len(names) > 1:
            self._cycle_f, self._expected_a = trackers["F"], trackers["A"]
            self._a_plan = replanned
        self.release_due += later
        for name in names[1:]:
            self.cycle_end += replanned.durations[name] - current.durations[name]
        self.cycle_end += later

    def _replan_pushed_a(self, event: Event) -> None:
        """Phase A re-planned from the state after a push (or its unplanned flight's
        touchdown) at event.t: to x_eq at rest as after the touchdown, in at most
        :data:`_PUSHED_A_LONGEST` planned phase A durations, ending before the cycle's longest
        rest (:data:`_REST_LONGEST`; run_gait prolongs the cycle); if the re-plan fails (a
        miss) the tracked phase A goes on."""
        v_plus = event.info["v_plus"]
        x = np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
        self._track_replanned_a(event.t, x, self._longest_a(event.t))

    def _longest_a(self, t: float) -> float:
        """The longest phase A from t [s]: :data:`_PUSHED_A_LONGEST` planned phase A
        durations, ending before the cycle's longest rest (:data:`_REST_LONGEST`)."""
        period = sum(self.plan.durations.values())
        longest = self.cycle_end + (_REST_LONGEST - 1.0) * period - t - _REST_MIN
        return min(_PUSHED_A_LONGEST * self._expected_a.duration, longest)

    def _track_replanned_a(self, t: float, x: np.ndarray, latest: float) -> None:
        """Phase A re-planned from x = (theta, theta_dot) at t [s] and tracked from t: the
        first re-plan that converges and that the stance QP can follow (:meth:`_trackable`),
        with the margins of :data:`PHASE_A_MARGINS` in turn, each lasting at most ``latest``
        [s], then as long as a pushed phase A (:meth:`_longest_a`). One that gives up a margin
        of the plan's or the cycle's time is a miss; if none is found the tracked phase A goes
        on (a miss)."""
        longest = max(latest, self._longest_a(t))
        planned = self._a_plan.settings
        for normal, clearance in PHASE_A_MARGINS:
            settings = replace(
                planned,
                normal_force_margin=planned.normal_force_margin if normal is None else normal,
                clearance=planned.clearance if clearance is None else clearance,
            )
            replanner = PhaseAReplanner(self.model, self._a_plan, settings)
            for duration in dict.fromkeys((latest, longest)):
                replanned = replanner.replan(x, duration)
                if replanned is None:
                    continue
                try:
                    tracker = self._tracker(replanned, "A")
                except PlanningError:
                    continue
                if not self._trackable(tracker):
                    continue
                given_up = [f"clearance {clearance} m"] if clearance is not None else []
                given_up += [f"up to {duration:.2f} s"] if duration > latest else []
                if given_up:
                    self._miss(t, f"phase A re-planned with {', '.join(given_up)}")
                self.trackers["A"], self.t_mode = tracker, t
                return
        self._miss(t, "phase A re-plan failed; the tracked phase A goes on")

    def _trackable(self, tracker: PhaseTracker) -> bool:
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
            np.all(lam_z >= self.qp.lambda_min)
            and np.all(np.abs(lam_x) <= cone)
            and np.all(np.abs(u) <= self.model.torque_limit)
        )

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


def _near(
    x: np.ndarray, reference: np.ndarray, threshold: tuple[float, float] = REPLAN_THRESHOLD
) -> bool:
    """x = (theta, theta_dot) within ``threshold`` (angles [rad], rates [rad/s]) of
    ``reference``."""
    off = np.abs(x - reference)
    return bool(np.all(off[:2] <= threshold[0]) and np.all(off[2:] <= threshold[1]))


class _LandingClock:
    """When the flight will touch down, from the CoM's parabola (eq. (4)) and the foot's
    height below the CoM in the planned touchdown posture, on the model and the take-off
    ground's height (the controller is not told the landing ground). The CoM's height above
    the foot is alpha1 sin(theta1) + alpha2 sin(theta1 + theta2), alpha1 = (m1 c1 + m2 l1) / m
    and alpha2 = m2 c2 / m (evaluated in floats: this runs at every flight tick).

    Args:
        model: the controller's robot.
        plan: the gait plan (its flight duration and touchdown posture).
        ground: the take-off ground's height (the foot's at the lift-off) [m].
    """

    def __init__(self, model: Acrobot, plan: GaitPlan, ground: float) -> None:
        p = model.params
        mass = p.m1 + p.m2
        self.alpha = ((p.m1 * p.c1 + p.m2 * p.l1) / mass, p.m2 * p.c2 / mass)
        self.g = model.g
        self.duration = plan.durations["F"]
        q_td, _ = plan.touchdown_state(model)
        self.foot_below_com = float(model.com(q_td)[1] - model.foot_position(q_td)[1])
        self.ground = float(ground)

    def remaining(self, q: Sequence[float] | np.ndarray, v: Sequence[float] | np.ndarray) -> float:
        """Predicted time to the touchdown [s] (0 if the CoM is already that low)."""
        a1, a2 = self.alpha
        t1, t12 = float(q[2]), float(q[2] + q[3])
        height = float(q[1]) + a1 * math.sin(t1) + a2 * math.sin(t12)
        vz = float(v[1]) + a1 * math.cos(t1) * v[2] + a2 * math.cos(t12) * (v[2] + v[3])
        drop = height - self.foot_below_com - self.ground
        g = self.g
        return max((vz + math.sqrt(max(vz * vz + 2 * g * drop, 0.0))) / g, 0.0)

    def progress(
        self, s: float, q: Sequence[float] | np.ndarray, v: Sequence[float] | np.ndarray
    ) -> tuple[float, float]:
        """(time into the plan's flight, its rate per second of flight) at s [s] after the
        flight plan's start: the plan's flight stretched over s + the predicted remaining
        time."""
        rate = self.duration / max(s + self.remaining(q, v), 1e-6)
        return min(rate * s, self.duration), rate


# chosen on the nominal gait (tracking to ~1e-4 rad with the plant = model); phase A's rate
# weight 200 (was 20) on the m2 + 5 % plant: with 20 its theta2dot error reached 1 rad/s within
# 75 ms of the touchdown and the stance slipped; the nominal metrics are unchanged
_DEFAULT_WEIGHTS = {
    "B": LQRWeights(angles=2000.0, rates=20.0, torque=0.01, terminal=100.0),
    "F": LQRWeights(angles=2000.0, rates=20.0, torque=0.01, terminal=1000.0),
    "A": LQRWeights(angles=2000.0, rates=200.0, torque=0.01, terminal=100.0),
    "rest": LQRWeights(angles=2000.0, rates=20.0, torque=0.01),
}


@dataclass
class CycleMetrics:
    """What one cycle achieved, beside the plan (angles in degrees).

    Attributes:
        index: cycle number (0 first).
        t_start: start of phase B [s]; t_liftoff, t_touchdown, t_end likewise [s].
        advance: foot x at the touchdown minus foot x in phase B [m].
        speed: advance / cycle duration [m/s].
        flight_time: touchdown time minus lift-off time [s].
        liftoff_direction, liftoff_direction_plan: atan2(zdot, xdot) of the CoM [deg].
        liftoff_momentum, liftoff_momentum_plan: L about the CoM [kg m^2/s].
        touchdown_posture, touchdown_posture_plan: (theta1, theta2) [deg].
        impulse: touchdown impulse (Lambda_x, Lambda_z) [N s]; impulse_ratio |Lx| / Lz.
        mu: the ground's friction coefficient.
        friction_ratio_max: the largest |lam_x| / lam_z over the cycle's stance (1 ms samples
            and the events; at a release the values before the torque step).
        lambda_z_min: the smallest lam_z over the same samples [N].
        peak_torque: largest |tau| [N m]; motor_energy: int |tau theta2dot| dt [J].
        misses: what the controllers could not do.
        outcome: "ok" or the event that ended the run.
    """

    index: int
    t_start: float
    t_liftoff: float = math.nan
    t_touchdown: float = math.nan
    t_end: float = math.nan
    advance: float = math.nan
    speed: float = math.nan
    flight_time: float = math.nan
    liftoff_direction: float = math.nan
    liftoff_direction_plan: float = math.nan
    liftoff_momentum: float = math.nan
    liftoff_momentum_plan: float = math.nan
    touchdown_posture: tuple[float, float] = (math.nan, math.nan)
    touchdown_posture_plan: tuple[float, float] = (math.nan, math.nan)
    impulse: tuple[float, float] = (math.nan, math.nan)
    impulse_ratio: float = math.nan
    mu: float = math.nan
    friction_ratio_max: float = math.nan
    lambda_z_min: float = math.nan
    peak_torque: float = math.nan
    motor_energy: float = math.nan
    misses: list[dict[str, Any]] = field(default_factory=list)
    outcome: str = "ok"

    @property
    def liftoff_direction_error(self) -> float:
        return self.liftoff_direction - self.liftoff_direction_plan

    @property
    def momentum_error_relative(self) -> float:
        return (self.liftoff_momentum - self.liftoff_momentum_plan) / abs(
            self.liftoff_momentum_plan
        )

    @property
    def touchdown_error(self) -> tuple[float, float]:
        a, b = self.touchdown_posture, self.touchdown_posture_plan
        return (a[0] - b[0], a[1] - b[1])

    def to_json(self) -> dict[str, Any]:
        data = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        data["liftoff_direction_error"] = self.liftoff_direction_error
        data["momentum_error_relative"] = self.momentum_error_relative
        data["touchdown_error"] = list(self.touchdown_error)
        return data


@dataclass
class GaitResult:
    """A simulated gait: the trajectory, the per-cycle metrics, the plan and how it ended.

    Attributes:
        trajectory: the whole run.
        cycles: one :class:`CycleMetrics` per cycle run (the last may have failed).
        plan: the plan tracked.
        modes: (time, mode) of each controller mode ("B", "release", "F", "A", "rest",
            "unplanned").
        world: the world the plant ran in.
        ended: "cycles" (all cycles run) or the physical event that ended the run.
        plan_report: what the plan reports (:meth:`GaitPlan.report` on the model).
        plant: the simulated robot's parameters; model: the controllers' robot's.
        identified: the robot the controllers identified and re-planned on, if they did.
    """

    trajectory: Trajectory
    cycles: list[CycleMetrics]
    plan: GaitPlan
    modes: list[tuple[float, str]]
    world: World
    ended: str
    plan_report: dict[str, Any]
    plant: AcrobotParams | None = None
    model: AcrobotParams | None = None
    identified: AcrobotParams | None = None

    def sample_labels(self) -> np.ndarray:
        """For each trajectory sample its mode: "phase_b", "flight", "phase_a" or "rest"."""
        names = {
            "B": "phase_b",
            "release": "phase_b",
            "F": "flight",
            "A": "phase_a",
            "rest": "rest",
            "unplanned": "flight",
        }
        starts = np.array([m[0] for m in self.modes])
        labels = np.array([names[m[1]] for m in self.modes])
        index = np.clip(np.searchsorted(starts, self.trajectory.t, side="right") - 1, 0, None)
        return np.where(self.trajectory.phase == "flight", "flight", labels[index])

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (``summary.json``)."""
        last = self.trajectory.events[-1].to_json() if self.trajectory.events else None
        return {
            "command": self.plan.command.key(),
            "world": {"mu": self.world.mu, "ground": asdict(self.world.ground)},
            "plan": self.plan_report,
            "plant": None if self.plant is None else asdict(self.plant),
            "model": None if self.model is None else asdict(self.model),
            "identified": None if self.identified is None else asdict(self.identified),
            "ended": {"how": self.ended, "t": self.trajectory.t_end, "last_event": last},
            "cycles": [c.to_json() for c in self.cycles],
        }


def _cycle_metrics(
    plant: Acrobot,
    part: Trajectory,
    index: int,
    world: World,
    report: dict[str, Any],
    misses: list[Miss],
    touchdown_t: float | None,
    release_t: float | None,
) -> CycleMetrics:
    """Metrics of one cycle from its trajectory (samples and events); ``touchdown_t``: the
    time of its planned touchdown [s] (None: not reached; an unplanned flight's does not
    count); ``release_t``: its torque step [s] (None: not reached), the planned lift-off the
    first at or after it."""
    m = CycleMetrics(index=index, t_start=float(part.t[0]), t_end=float(part.t[-1]), mu=world.mu)
    m.liftoff_direction_plan = report["liftoff_direction_deg"]
    m.liftoff_momentum_plan = report["liftoff_momentum"]
    m.touchdown_posture_plan = tuple(report["touchdown_posture_deg"])
    lift = [e for e in part.events_of("liftoff") if release_t is not None and e.t >= release_t]
    land = [e for e in part.events_of("touchdown") if e.t == touchdown_t]
    if lift:
        e = lift[0]
        v_com = plant.com_velocity(e.q, e.v)
        m.t_liftoff = e.t
        m.liftoff_direction = math.degrees(math.atan2(v_com[1], v_com[0]))
        m.liftoff_momentum = plant.angular_momentum(e.q, e.v)
    if land:
        e = land[0]
        m.t_touchdown = e.t
        m.touchdown_posture = tuple(np.degrees(e.q[2:]).tolist())
        m.impulse = tuple(np.asarray(e.info["impulse"]).tolist())
        m.impulse_ratio = abs(m.impulse[0]) / m.impulse[1]
        m.advance = float(e.q[0] - part.q[0, 0])
        m.speed = m.advance / (m.t_end - m.t_start)
    if lift and land:
        m.flight_time = m.t_touchdown - m.t_liftoff
    # at a release the values before the torque step count: after it the contact is gone
    # (at once in pinhop's simulator; over MuJoCo's debounce, its soft contact's force
    # decaying meanwhile)
    end = m.t_liftoff if lift else -math.inf
    released = (part.t >= (math.inf if release_t is None else release_t)) & (part.t <= end)
    stance = (part.phase == "stance") & ~released
    lam = part.lam[stance]
    times = np.arange(part.t[0], part.t[-1], _SAMPLE)
    if release_t is not None:
        times = times[(times < release_t) | (times > end)]
    dense = _stance_forces(plant, part, times)
    forces = np.vstack([lam, dense]) if dense.size else lam
    if forces.size:
        m.lambda_z_min = float(forces[:, 1].min())
        positive = forces[:, 1] > 0
        ratio = np.abs(forces[:, 0]) / np.where(positive, forces[:, 1], np.nan)
        m.friction_ratio_max = float(np.nanmax(ratio)) if positive.any() else math.inf
    m.peak_torque = float(np.abs(part.tau).max())
    power = np.abs(part.tau * part.v[:, 3])
    m.motor_energy = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(part.t)))
    m.misses = [asdict(x) for x in misses if m.t_start <= x.t <= m.t_end]
    return m


def _stance_forces(plant: Acrobot, part: Trajectory, times: np.ndarray) -> np.ndarray:
    """lam of the plant on the dense output at ``times`` that fall in stance, with the torque
    the log holds at the previous sample (zero-order reading of the logged torque)."""
    stance = PinnedStance(plant)
    forces = [np.zeros((0, 2))]
    for phase, t0, t1 in part.segments():
        if phase != "stance" or t1 <= t0:
            continue
        inside = times[(times > t0) & (times < t1)]
        if not inside.size:
            continue
        qs, vs = part.sample(inside)
        index = np.clip(np.searchsorted(part.t, inside, side="right") - 1, 0, part.t.size - 1)
        forces.append(stance.solve_many(qs, vs, part.tau[index])[:, 2:])
    return np.vstack(forces)


def _run_to(
    simulator: Callable[..., Trajectory],
    plant: Acrobot,
    controller: GaitController,
    pieces: list[Trajectory],
    start: tuple[np.ndarray, np.ndarray, float],
    end: float,
    rest: float,
    options: dict[str, Any],
) -> tuple[str, np.ndarray, np.ndarray, float]:
    """Simulate the stance from ``start`` = (q, v, t [s]) to ``end`` [s]; an unplanned flight
    (a push's) still airborne then is simulated to its touchdown, followed by ``rest`` [s] of
    stance (none if 0). The pieces are appended to ``pieces``; returns (outcome, q, v, t) at
    the end, the outcome "ok", a failure event of :data:`FAILURES` or "no touchdown"."""
    q, v, t = start
    phase = "stance"
    stop: tuple[str, ...] = ()
    while True:
        # sampled data: the torque of the last tick acts across an impact until the next
        impulse = pieces[-1].events[-1] if pieces and pieces[-1].events else None
        landed = impulse is not None and (
            impulse.kind == "touchdown"
            or (impulse.kind == "push" and pieces[-1].t_end - impulse.t <= 2 * _AFTER_PUSH)
        )
        hold = float(pieces[-1].tau[-1]) if landed and options["rate"] is not None else None
        piece = simulator(
            plant, controller, q, v, end, phase, t0=t, hold=hold, stop_after=stop, **options
        )
        pieces.append(piece)
        phase, q, v = piece.final
        t = piece.t_end
        last = piece.events[-1].kind if piece.events else None
        if last in FAILURES:
            return str(last), q, v, t
        if phase == "flight" and stop:
            return "no touchdown", q, v, t
        if phase == "stance" and (not stop or rest <= 0):
            return "ok", q, v, t
        if phase == "flight":
            end, stop = t + 1.0, ("touchdown",)
        else:
            end, stop = max(controller.cycle_end, t + rest), ()


def _balance(
    simulator: Callable[..., Trajectory],
    plant: Acrobot,
    controller: GaitController,
    pieces: list[Trajectory],
    state: tuple[np.ndarray, np.ndarray, float],
    start: float,
    options: dict[str, Any],
) -> tuple[str, np.ndarray, np.ndarray, float]:
    """The rest prolonged, _REST_MIN [s] at a time, until the state is back within
    :data:`SETTLED` of x_eq
    (:data:`_REST_LONGEST`); a prolonged rest is a miss. Returns (outcome, q, v, t)."""
    q, v, t = state
    plan = controller.plan
    latest = start + _REST_LONGEST * sum(plan.durations.values())
    outcome, t_rest = "ok", t
    while outcome == "ok" and t < latest - 1e-9:
        x = np.array([q[2], q[3], v[2], v[3]])
        if _near(x, np.concatenate([plan.theta_eq, np.zeros(2)]), SETTLED):
            break
        end = min(t + _REST_MIN, latest)
        outcome, q, v, t = _run_to(
            simulator, plant, controller, pieces, (q, v, t), end, 0.0, options
        )
    if t > t_rest:
        controller.note(t_rest, f"rest prolonged by {t - t_rest:.2f} s to balance at x_eq")
    return outcome, q, v, t


def run_gait(
    plant: Acrobot,
    plan: GaitPlan,
    cycles: int,
    world: World | None = None,
    model: Acrobot | None = None,
    progress: Callable[[str], None] | None = None,
    rate: float | None = 1000.0,
    simulator: Callable[..., Trajectory] = simulate,
    cycle_pushes: Sequence[Sequence[Push]] = (),
    identify: bool = True,
    **simulation: Any,
) -> GaitResult:
    """Simulate ``cycles`` hopping cycles from x_eq at rest, chained without any reset.

    Args:
        plant: the simulated robot (its true Pinocchio dynamics are integrated).
        plan: the gait plan (:func:`pinhop.plan.plan_gait`).
        cycles: number of cycles (>= 1).
        world: the ground and its mu; default ``World(mu=plan.command.mu)`` on flat ground.
        model: the robot the controllers believe in; default the plant.
        progress: called with one line per phase and per cycle, e.g. ``print``.
        rate: control rate [Hz] (sampled data, zero-order hold; default 1 kHz); None runs
            the continuous-time law (the accuracy reference, far slower).
        simulator: the plant's simulator, with the arguments of :func:`pinhop.sim.simulate.simulate`
            (e.g. :func:`pinhop.sim.mujoco.plant.simulate_mujoco`); default pinhop's own.
        cycle_pushes: cycle k's pushes (:class:`pinhop.push.Push`) timed from that cycle's
            start [s] (its phase B's, wherever a prolonged rest put it), k = 0, 1, ...
        identify: let the controller identify the plant from its first phase B and flight
            and re-plan on it (:class:`GaitController`; sampled data only: with ``rate``
            None the record would hold the integrator's stages, not a held torque).
        **simulation: passed to the simulator (``rtol``, ``atol``, ``pushes`` timed from
            the run's start, ...).

    Returns:
        The :class:`GaitResult`; a run that ends in a physical event (slip, fall, inconsistent
        lift-off or touchdown) keeps its log up to there and says so in ``ended``.
    """
    if not (isinstance(cycles, int) and cycles >= 1):
        raise PlanningError(f"cycles={cycles!r}, expected an integer >= 1")
    world = World(mu=plan.command.mu) if world is None else world
    model = plant if model is None else model
    say = progress or (lambda line: None)
    # the record holds the torque between ticks; a continuous-time law has no ticks
    controller = GaitController(model, plan, identify=identify and rate is not None)
    durations = plan.durations
    theta_eq = plan.theta_eq
    q = np.array([0.0, world.ground.height(0.0), theta_eq[0], theta_eq[1]])
    v = np.zeros(4)
    t = 0.0
    parts: list[Trajectory] = []
    metrics: list[CycleMetrics] = []
    ended = "cycles"
    if not all(isinstance(p, Push) and p.t >= 0 for c in cycle_pushes for p in c):
        raise StateError(
            f"cycle_pushes={cycle_pushes!r}, expected per cycle a sequence of pinhop.push.Push "
            "timed from the cycle's start (t >= 0 [s])"
        )
    pushes = list(simulation.pop("pushes", ()))
    options = {"world": world, "progress": say, "rate": rate, **simulation}
    for k in range(cycles):
        say(f"cycle {k + 1}/{cycles}: phase B from t = {t:.3f} s")
        controller.start_cycle(t)
        pieces: list[Trajectory] = []
        start = t
        mine = cycle_pushes[k] if k < len(cycle_pushes) else ()
        options["pushes"] = pushes + [Push(start + p.t, p.impulse) for p in mine]
        # phase B to its release (a push's unplanned flight airborne then lands first)
        outcome = "ok"
        while outcome == "ok" and controller.release_due > t + 1e-9:
            # to the release due, a piece ending just after each push (its re-plan may move
            # the release)
            due = controller.release_due
            ends = [p.t + _AFTER_PUSH for p in options["pushes"] if t <= p.t < due] + [due]
            identified = controller.identification_due  # it may move the release
            end = min(ends + ([identified] if t + 1e-9 < identified < due else []))
            outcome, q, v, t = _run_to(
                simulator, plant, controller, pieces, (q, v, t), end, 0.0, options
            )
            if end == due == controller.release_due:
                break  # at the release (a fixed-step plant, MuJoCo's, ends on its own grid)
        # the plan the lift-off tracks (the identified robot's, once it is)
        report = controller.plan.report(controller.model)
        if outcome == "ok":
            controller.release(t)
            piece = simulator(
                plant,
                controller,
                q,
                v,
                t + durations["F"] + 1.0,
                "stance",
                t0=t,
                stop_after=("touchdown",),
                **options,
            )
            pieces.append(piece)
            _, q, v = piece.final
            t = piece.t_end  # a soft contact's touchdown ends its piece after the event
            last = piece.events[-1].kind if piece.events else None
            outcome = str(last) if last in FAILURES else "ok"
        if outcome == "ok" and controller.touchdown_t is not None:  # the planned touchdown
            say(f"cycle {k + 1}/{cycles}: phase A from t = {t:.3f} s")
            end = max(controller.cycle_end, controller.phase_a_end + _REST_MIN)
            outcome, q, v, t = _run_to(
                simulator, plant, controller, pieces, (q, v, t), end, _REST_MIN, options
            )
            if outcome == "ok":
                outcome, q, v, t = _balance(
                    simulator, plant, controller, pieces, (q, v, t), start, options
                )
        elif outcome == "ok":
            outcome = "no touchdown"
        part = Trajectory.concatenate(pieces)
        parts.append(part)
        cycle = _cycle_metrics(
            plant,
            part,
            k,
            world,
            report,
            controller.misses,
            controller.touchdown_t,
            controller.release_t,
        )
        cycle.outcome = outcome
        metrics.append(cycle)
        say(
            f"cycle {k + 1}/{cycles}: {outcome}; advance {cycle.advance:.3f} m, flight "
            f"{cycle.flight_time:.3f} s, lift-off {cycle.liftoff_direction_error:+.3f} deg / "
            f"L {100 * cycle.momentum_error_relative:+.2f} %, touchdown "
            f"({cycle.touchdown_error[0]:+.3f}, {cycle.touchdown_error[1]:+.3f}) deg, "
            f"|lam_x|/lam_z <= {cycle.friction_ratio_max:.3f}"
        )
        if outcome != "ok":
            ended = outcome
            break
    trajectory = Trajectory.concatenate(parts)
    return GaitResult(
        trajectory,
        metrics,
        plan,
        list(controller.log),
        world,
        ended,
        plan.report(model),
        plant.params,
        model.params,
        controller.identified,
    )
