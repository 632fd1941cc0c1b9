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
landing that leaves a phase A to rest, not the nominal posture), and the flight is checked
against its reference at :data:`_FLIGHT_CHECKS` of it and re-planned if off (the model's flight
is not the plant's). A controller that cannot meet its purpose (an infeasible QP, a release
that does not release, a re-plan that fails) records a miss and does its best; only physical
events end a run.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from pinhop.contact import PinnedStance
from pinhop.control.tracking import LQRWeights, PhaseTracker, RestBalance
from pinhop.errors import InfeasibleError, PlanningError
from pinhop.model import Acrobot, AcrobotParams
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.replan import FlightReplanner, PhaseAReplanner
from pinhop.plan.symbolic import SymbolicAcrobot
from pinhop.qp import SolverError, StanceQP, stance_affine
from pinhop.simulate import Event, Trajectory, simulate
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
    """

    def __init__(
        self,
        model: Acrobot,
        plan: GaitPlan,
        weights: dict[str, LQRWeights] | None = None,
        dt: float = 1e-3,
    ) -> None:
        self.model, self.plan = model, plan
        weights = {**_DEFAULT_WEIGHTS, **(weights or {})}
        symbolic = SymbolicAcrobot(model)
        self.rest = RestBalance(plan, symbolic, weights["rest"], dt)
        flight = PhaseTracker(plan, model, symbolic, "F", weights["F"], dt)
        self._nominal_a = PhaseTracker(plan, model, symbolic, "A", weights["A"], dt, self.rest.cost)
        self.trackers = {
            "B": PhaseTracker(plan, model, symbolic, "B", weights["B"], dt),
            "F": flight,
            "A": self._nominal_a,
        }
        self._nominal_f = flight
        self._replanner = PhaseAReplanner(model, plan)
        self._flight_replanner = FlightReplanner(model, plan)
        self._expected_a = self._nominal_a  # phase A as planned for this cycle's touchdown
        self._symbolic, self._weights, self._dt = symbolic, weights, dt
        command = plan.command
        lambda_min = 0.05 * model.weight if command.lambda_min is None else command.lambda_min
        self.qp = StanceQP(model, lambda_min=lambda_min, mu=command.mu)
        self.mode, self.t_mode = "rest", 0.0
        self._landing = _LandingClock(model, plan, 0.0)
        self._flight_plan, self._flight_start = plan, 0.0
        self._foot_liftoff = np.zeros(2)
        self._flight_checks: list[float] = []
        # a flight re-plan leaves the plan's shortest rest, as the cycle plan does (a longer
        # phase A is cheaper, and a re-plan would otherwise trade the landing for it)
        self._rest_min = plan.settings.durations["rest"][0]
        self.cycle_end = sum(plan.durations.values())
        self.misses: list[Miss] = []
        self.log: list[tuple[float, str]] = []

    def _enter(self, t: float, mode: str) -> None:
        self.mode, self.t_mode = mode, t
        self.log.append((t, mode))

    def start_cycle(self, t: float) -> None:
        """Phase B begins at t [s]; the cycle ends at t + the plan's cycle time."""
        self._enter(t, "B")
        self.trackers["F"], self._expected_a = self._nominal_f, self._nominal_a
        self._replanner = PhaseAReplanner(self.model, self.plan)
        self.cycle_end = t + sum(self.plan.durations.values())

    @property
    def phase_a_end(self) -> float:
        """When the current phase A reaches x_eq [s] (after a touchdown)."""
        return self.t_mode + self.trackers["A"].duration

    def release(self, t: float) -> None:
        """The plan's torque step at t [s]: from now on the flight's first torque (the
        simulator's lift-off follows where the contact would have to pull)."""
        self._enter(t, "release")

    def _miss(self, t: float, what: str) -> None:
        if not self.misses or self.misses[-1].what != what or self.misses[-1].mode != self.mode:
            self.misses.append(Miss(t, self.mode, what))

    def on_event(self, event: Event) -> None:
        if event.kind == "liftoff":
            self._enter(event.t, "F")
            self._start_flight(event)
        elif event.kind == "touchdown":
            self._enter(event.t, "A")
            self._replan_phase_a(event)

    def _start_flight(self, event: Event) -> None:
        """At the lift-off: the nominal flight, re-planned if the launch is off the plan."""
        self._foot_liftoff = self.model.foot_position(event.q)
        self._flight_checks = [event.t + f * self.plan.durations["F"] for f in _FLIGHT_CHECKS]
        self.trackers["F"], self._flight_plan, self._flight_start = (
            self._nominal_f,
            self.plan,
            event.t,
        )
        self._landing = _LandingClock(self.model, self.plan, self._foot_liftoff[1])
        self._replan_flight(event.t, event.q, event.v, self._nominal_f.x_ref[0], None)

    def _replan_flight(
        self, t: float, q: np.ndarray, v: np.ndarray, reference: np.ndarray, torque: float | None
    ) -> None:
        """The rest of the flight and phase A re-planned together from the state at t
        (:class:`pinhop.plan.replan.FlightReplanner`) when it is off ``reference`` (the
        tracked flight's state now) by more than :data:`REPLAN_THRESHOLD`: a plant that is
        not the model launches with another CoM velocity and L, and lands in the nominal
        touchdown posture with post-impact rates from which no phase A exists (m2 + 5 %:
        +0.53 rad/s in theta1dot), and its flight is not the model's. Near the reference, or
        if the re-plan fails (a miss), the tracked flight is kept. ``torque``: the torque
        now, after the lift-off (a re-plan in flight continues it); None at the lift-off."""
        model = self.model
        x = np.array([q[2], q[3], v[2], v[3]])
        if _near(x, reference):
            return
        latest = self.cycle_end - t - self._landing.remaining(q, v) - self._rest_min
        com = model.com(q) - self._foot_liftoff
        elapsed = self._landing.progress(t - self._flight_start, q, v)[0]
        replanned = self._flight_replanner.replan(
            x,
            com,
            model.com_velocity(q, v),
            latest,
            self._flight_plan,
            elapsed,
            t - self.t_mode,
            torque,
        )
        if replanned is None:
            self._miss(t, "flight re-plan failed; the tracked flight is kept")
            return
        try:
            flight = self._tracker(replanned, "F")
            expected_a = self._tracker(replanned, "A")
        except PlanningError as error:
            self._miss(t, f"{error}; the tracked flight is kept")
            return
        self.trackers["F"], self._expected_a = flight, expected_a
        self._flight_plan, self._flight_start = replanned, t
        self._landing = _LandingClock(model, replanned, self._foot_liftoff[1])
        self._replanner = PhaseAReplanner(model, replanned)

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
        replanned = self._replanner.replan(x, self.cycle_end - event.t - _REST_MIN)
        if replanned is None:
            self._miss(event.t, "phase A re-plan failed; the planned phase A is tracked")
            return
        try:
            self.trackers["A"] = self._tracker(replanned, "A")
        except PlanningError as error:
            self._miss(event.t, f"{error}; the planned phase A is tracked")

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        _, _, theta1, theta2 = q.tolist()
        _, _, rate1, rate2 = v.tolist()
        x = (theta1, theta2, rate1, rate2)
        s = t - self.t_mode
        if phase == "flight":
            return self._clip(self._flight_torque(t, q, v, x))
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
        return self._through_qp(t, q, v, desired)

    def _flight_torque(
        self, t: float, q: np.ndarray, v: np.ndarray, x: tuple[float, float, float, float]
    ) -> float:
        """The flight's TVLQR on the plan's path re-timed so that its end, the touchdown
        posture, comes at the predicted touchdown (the paper's t_f, section 4)."""
        flight = self.trackers["F"]
        if self.mode != "F":
            return flight.torque(0.0, x)
        if self._flight_checks and t >= self._flight_checks[0]:
            self._flight_checks.pop(0)
            s_ref, rate = self._landing.progress(t - self._flight_start, q, v)
            reference, _, _ = flight.reference(s_ref)
            reference[2:] *= rate
            self._replan_flight(t, q, v, reference, flight.torque(s_ref, x, rate))
            flight = self.trackers["F"]
        s_ref, rate = self._landing.progress(t - self._flight_start, q, v)
        return flight.torque(s_ref, x, rate)

    def _clip(self, tau: float) -> float:
        limit = self.model.torque_limit
        return min(max(tau, -limit), limit)

    def _through_qp(self, t: float, q: np.ndarray, v: np.ndarray, desired: float) -> float:
        """The stance QP's torque nearest to ``desired`` that keeps the contact (eq. (6))."""
        try:
            return self.qp.nearest_torque(q, v, desired)
        except InfeasibleError:
            self._miss(t, "no torque keeps the stance contact (QP infeasible)")
            return self._clip(desired)
        except SolverError:
            # the QP's optimum is the clip of the desired torque to its feasible interval
            self._miss(t, "proxsuite did not converge; the closed-form optimum was used")
            interval = self.qp.torque_interval(stance_affine(self.model, q, v))
            return min(max(desired, interval.low), interval.high)


def _near(x: np.ndarray, reference: np.ndarray) -> bool:
    """x = (theta, theta_dot) within :data:`REPLAN_THRESHOLD` of ``reference``."""
    off = np.abs(x - reference)
    return bool(np.all(off[:2] <= REPLAN_THRESHOLD[0]) and np.all(off[2:] <= REPLAN_THRESHOLD[1]))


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

    def remaining(self, q: np.ndarray, v: np.ndarray) -> float:
        """Predicted time to the touchdown [s] (0 if the CoM is already that low)."""
        a1, a2 = self.alpha
        t1, t12 = float(q[2]), float(q[2] + q[3])
        height = float(q[1]) + a1 * math.sin(t1) + a2 * math.sin(t12)
        vz = float(v[1]) + a1 * math.cos(t1) * v[2] + a2 * math.cos(t12) * (v[2] + v[3])
        drop = height - self.foot_below_com - self.ground
        g = self.g
        return max((vz + math.sqrt(max(vz * vz + 2 * g * drop, 0.0))) / g, 0.0)

    def progress(self, s: float, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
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
        modes: (time, mode) of each controller mode ("B", "F", "A", "rest").
        world: the world the plant ran in.
        ended: "cycles" (all cycles run) or the physical event that ended the run.
        plan_report: what the plan reports (:meth:`GaitPlan.report` on the model).
        plant: the simulated robot's parameters; model: the controllers' robot's.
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

    def sample_labels(self) -> np.ndarray:
        """For each trajectory sample its mode: "phase_b", "flight", "phase_a" or "rest"."""
        names = {
            "B": "phase_b",
            "release": "phase_b",
            "F": "flight",
            "A": "phase_a",
            "rest": "rest",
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
) -> CycleMetrics:
    """Metrics of one cycle from its trajectory (samples and events)."""
    m = CycleMetrics(index=index, t_start=float(part.t[0]), t_end=float(part.t[-1]), mu=world.mu)
    m.liftoff_direction_plan = report["liftoff_direction_deg"]
    m.liftoff_momentum_plan = report["liftoff_momentum"]
    m.touchdown_posture_plan = tuple(report["touchdown_posture_deg"])
    lift = part.events_of("liftoff")
    land = part.events_of("touchdown")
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
    # at a release the values before the torque step count (after it the contact is gone)
    released = np.isin(part.t, [e.t for e in lift])
    stance = (part.phase == "stance") & ~released
    lam = part.lam[stance]
    times = np.arange(part.t[0], part.t[-1], _SAMPLE)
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
    forces = []
    for phase, t0, t1 in part.segments():
        if phase != "stance" or t1 <= t0:
            continue
        inside = times[(times > t0) & (times < t1)]
        if not inside.size:
            continue
        qs, vs = part.sample(inside)
        index = np.clip(np.searchsorted(part.t, inside, side="right") - 1, 0, part.t.size - 1)
        for q, v, k in zip(qs, vs, index, strict=True):
            forces.append(stance.solve(q, v, float(part.tau[k]))[2:])
    return np.array(forces).reshape(-1, 2)


def run_gait(
    plant: Acrobot,
    plan: GaitPlan,
    cycles: int,
    world: World | None = None,
    model: Acrobot | None = None,
    progress: Callable[[str], None] | None = None,
    rate: float | None = 1000.0,
    simulator: Callable[..., Trajectory] = simulate,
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
        simulator: the plant's simulator, with the arguments of :func:`pinhop.simulate.simulate`
            (e.g. :func:`pinhop.mujoco_plant.simulate_mujoco`); default pinhop's own.
        **simulation: passed to the simulator (``rtol``, ``atol``, ``pushes``, ...).

    Returns:
        The :class:`GaitResult`; a run that ends in a physical event (slip, fall, inconsistent
        lift-off or touchdown) keeps its log up to there and says so in ``ended``.
    """
    if not (isinstance(cycles, int) and cycles >= 1):
        raise PlanningError(f"cycles={cycles!r}, expected an integer >= 1")
    world = World(mu=plan.command.mu) if world is None else world
    model = plant if model is None else model
    say = progress or (lambda line: None)
    controller = GaitController(model, plan)
    report = plan.report(model)
    durations = plan.durations
    theta_eq = plan.theta_eq
    q = np.array([0.0, world.ground.height(0.0), theta_eq[0], theta_eq[1]])
    v = np.zeros(4)
    t = 0.0
    parts: list[Trajectory] = []
    metrics: list[CycleMetrics] = []
    ended = "cycles"
    options = {"world": world, "progress": say, "rate": rate, **simulation}
    for k in range(cycles):
        say(f"cycle {k + 1}/{cycles}: phase B from t = {t:.3f} s")
        controller.start_cycle(t)
        pieces = []
        outcome = "ok"
        phase = "stance"
        stages = (
            (t + durations["B"], ()),
            (t + durations["B"] + durations["F"] + 1.0, ("touchdown",)),
        )
        for stage, (t_end, stop) in enumerate(stages):
            if stage == 1:
                controller.release(t)
            piece = simulator(
                plant, controller, q, v, t_end, phase, t0=t, stop_after=stop, **options
            )
            pieces.append(piece)
            phase, q, v = piece.final
            last = piece.events[-1].kind if piece.events else None
            t = piece.t_end  # a soft contact's touchdown ends its piece after the event
            if last in FAILURES:
                outcome = last
                break
            if last == "touchdown":
                break
        if outcome == "ok" and pieces[-1].events and pieces[-1].events[-1].kind == "touchdown":
            say(f"cycle {k + 1}/{cycles}: phase A from t = {t:.3f} s")
            end = max(controller.cycle_end, controller.phase_a_end + _REST_MIN)
            # sampled data: the torque of the last tick acts across the impact until the next
            hold = None if rate is None else float(pieces[-1].tau[-1])
            settle = simulator(plant, controller, q, v, end, "stance", t0=t, hold=hold, **options)
            pieces.append(settle)
            _, q, v = settle.final
            t = settle.t_end
            if settle.events and settle.events[-1].kind in FAILURES:
                outcome = settle.events[-1].kind
        elif outcome == "ok":
            outcome = "no touchdown"
        part = Trajectory.concatenate(pieces)
        parts.append(part)
        cycle = _cycle_metrics(plant, part, k, world, report, controller.misses)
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
        report,
        plant.params,
        model.params,
    )
