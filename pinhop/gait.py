"""Continuous hopping gait (paper section 5.3, Fig. 10): plan one cycle, then chain cycles.

A cycle is the paper's sequence of phases, each run by its own controller on the real
Pinocchio hybrid simulation (:func:`pinhop.simulate.simulate`):

    phase B (x_eq -> x_pl, 5.2.1) -> lift-off stance (section 3) -> flight (section 4)
    -> touchdown impact -> phase A (post-impact state -> x_eq, 5.2.2, then balance)

and the next cycle starts from the state the last one actually ended in (nothing is reset).
The gait runs on the paper's ideal no-slip contact, ``GAIT_WORLD = World(mu=math.inf)``
(flat ground), in every instant: its lift-off stance needs unbounded friction (a lift-off that
respects a finite cone is the paper's future work, DESIGN.md Findings). Phases A and B keep
within the finite friction ``mu`` of the targets through their stance QPs; the simulator does
not check that cone on this world, the tests check it on the logged lam. Measured on the
nominal gait: the touchdown impulse has |Lambda_x| / Lambda_z = 1.18, so that impact needs
mu >= 1.18 to stick (with ``plan_phase_b_forward(..., impulse_mu=1.0)`` no start converged at
these targets).

The plan of a cycle (:func:`plan_cycle`) is phase B's: the stance from x_eq at rest to the
lift-off, planned by forward shooting so that the lift-off has direction phi_d and the exact
L_d of the flight planner's path (:func:`pinhop.control.phase_b_forward.plan_phase_b_forward`;
the paper's backward h_tdb cannot reach any U_dC arc on this robot, see that module). phase A
ends in the same x_eq (``theta2_eq``), so the cycle closes. It is cached on disk, keyed by the
targets, the URDF text and the package version.

Nominal targets (ours): phi_d = 55 deg, theta_td = (93, -10) deg, landing elbow rate -2 rad/s,
flight path without fold, theta_eq = (105.33, -67.8) deg. The paper's phi_d = 60 deg,
theta_td = (120, 30) deg (ours) lands with L_O = +2.13 kg m^2/s about the foot (falling
backwards) and no elbow torque keeps the contact after that impact (benchmarks/gait_targets.py);
a hop from rest at x_eq is a small one on this robot (about 0.1 s of flight), so the landing
posture is chosen near the balanced one, where phase A has little momentum to remove.
"""

from __future__ import annotations

import hashlib
import json
import math
import pickle
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.control.flight import FlightController
from pinhop.control.flight_plan import FlightPlanner
from pinhop.control.phase_b_forward import (
    ForwardPhaseBController,
    ForwardPhaseBPlan,
    plan_phase_b_forward,
)
from pinhop.control.touchdown import PhaseAController
from pinhop.errors import PlanningError
from pinhop.model import Acrobot
from pinhop.simulate import Event, Trajectory, simulate
from pinhop.world import World

__all__ = [
    "GAIT_WORLD",
    "CycleMetrics",
    "CyclePlan",
    "GaitController",
    "GaitResult",
    "GaitTargets",
    "HopController",
    "plan_cycle",
    "run_gait",
    "sub_phase_labels",
]


@dataclass(frozen=True)
class GaitTargets:
    """What the gait is asked for.

    Attributes:
        phi_d: lift-off direction of the CoM velocity [rad] (paper: 60 deg; ours 55 deg).
        theta_td: touchdown posture (theta1, theta2) [rad], our convention (the paper's
            (120 deg, -30 deg) is ours (120 deg, +30 deg); ours (105, -10) deg).
        theta2_rate_td: elbow rate at the touchdown [rad/s] (the flight lands with it).
        flight_fold: fold amplitude of the flight planner's nominal path, which defines L_d [rad].
        theta2_eq: elbow angle of x_eq, where phase A ends and phase B starts [rad].
        t_a: duration of phase A [s] (paper: 4 s).
        t_hold: balance at x_eq between phase A and phase B [s].
        mu: friction coefficient of phases A and B [-].
        lambda_min_fraction: lam_z bound of phases A and B, as a fraction of the weight [-].
    """

    phi_d: float = math.radians(55.0)
    theta_td: tuple[float, float] = (math.radians(93.0), math.radians(-10.0))
    theta2_rate_td: float = -2.0
    flight_fold: float = 0.0
    theta2_eq: float = math.radians(-67.8)
    t_a: float = 4.0
    t_hold: float = 0.5
    mu: float = 1.0
    lambda_min_fraction: float = 0.05

    def __post_init__(self) -> None:
        if not 0.0 < self.phi_d < math.pi:
            raise PlanningError(f"phi_d={math.degrees(self.phi_d):.2f} deg, expected in (0, 180)")
        for name in ("t_a", "mu", "lambda_min_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise PlanningError(f"{name}={value!r}, expected a finite value > 0")
        if not (math.isfinite(self.t_hold) and self.t_hold >= 0):
            raise PlanningError(f"t_hold={self.t_hold!r}, expected a finite value >= 0 [s]")

    def lambda_min(self, robot: Acrobot) -> float:
        """lam_z bound of phases A and B [N]."""
        return self.lambda_min_fraction * robot.weight

    def flight_planner(self, robot: Acrobot) -> FlightPlanner:
        """The flight planner of the gait: its path defines L_d and lands with the elbow rate."""
        return FlightPlanner(
            robot, self.theta_td, nominal_fold=self.flight_fold, theta2_rate_td=self.theta2_rate_td
        )


@dataclass(frozen=True)
class CyclePlan:
    """The plan of one gait cycle.

    Attributes:
        targets: the targets it was planned for.
        phase_b: the stance from x_eq to the lift-off, x_pl and theta_eq (section 5.2.1).
        planning_time: wall-clock time of the cold planning [s].
    """

    targets: GaitTargets
    phase_b: ForwardPhaseBPlan
    planning_time: float

    @property
    def theta_eq(self) -> np.ndarray:
        """The equilibrium posture x_eq that phase A reaches and phase B starts from [rad]."""
        return np.asarray(self.phase_b.theta_eq, dtype=float)

    def start_state(self) -> tuple[np.ndarray, np.ndarray]:
        """x_eq at rest with the foot at the origin: where the nominal gait starts."""
        return self.phase_b.q_eq.copy(), np.zeros(4)


_CACHE_FORMAT = 2  # bump when CyclePlan's pickled content changes


def _cache_key(robot: Acrobot, targets: GaitTargets) -> str:
    from pinhop import __version__

    key = {"targets": asdict(targets), "version": __version__, "format": _CACHE_FORMAT}
    text = json.dumps(key, sort_keys=True)
    return hashlib.sha256((text + robot.urdf_xml).encode()).hexdigest()[:24]


def plan_cycle(
    robot: Acrobot,
    targets: GaitTargets | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
) -> CyclePlan:
    """Plan a gait cycle: the lift-off, then phase B aimed at the lift-off's U_dC arc.

    Args:
        robot: the acrobot.
        targets: the gait targets (default: the paper's).
        cache_dir: folder of the plan cache (None: no cache). The key hashes the targets,
            the URDF text and the package version, so a changed robot is re-planned.
        progress: called with one line per planning step.
    """
    targets = GaitTargets() if targets is None else targets
    say = progress if progress is not None else (lambda line: None)
    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"cycle-{_cache_key(robot, targets)}.pkl"
        if path.is_file():
            with path.open("rb") as f:
                plan = pickle.load(f)
            say(f"plan: cached ({path})")
            return plan
    start = time.perf_counter()
    say(
        f"plan: phase B from x_eq (theta2_eq = {math.degrees(targets.theta2_eq):.2f} deg) to the "
        "lift-off ..."
    )
    phase_b = plan_phase_b_forward(
        robot,
        targets.theta2_eq,
        targets.phi_d,
        targets.flight_planner(robot),
        targets.lambda_min(robot),
        targets.mu,
    )
    elapsed = time.perf_counter() - start
    say(
        f"plan: phase B {phase_b.t_pl:.3f} s, lift-off at {phase_b.t_lo:.3f} s, theta_eq = "
        f"({math.degrees(phase_b.theta_eq[0]):.2f}, {math.degrees(phase_b.theta_eq[1]):.2f}) deg"
        f", {phase_b.iterations} iterations ({elapsed:.1f} s)"
    )
    plan = CyclePlan(targets, phase_b, elapsed)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            pickle.dump(plan, f)
    return plan


class HopController:
    """One hop: the lift-off controller in stance, the flight controller in flight.

    Args:
        liftoff: the lift-off controller (section 3); None before the first lift-off stance.
        flight: the flight controller (section 4), e.g. with the lift-off plan's planner.
    """

    def __init__(self, liftoff: Any | None, flight: Any) -> None:
        self.liftoff, self.flight = liftoff, flight

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        controller = self.liftoff if phase == "stance" else self.flight
        return controller.torque(t, q, v, phase)

    def on_event(self, event: Event) -> None:
        for controller in (self.liftoff, self.flight):
            hook = getattr(controller, "on_event", None)
            if callable(hook):
                hook(event)


GAIT_WORLD = World(mu=math.inf)
"""The world the gait runs on: the paper's ideal contact on flat ground (module docstring)."""

PhaseAFactory = Callable[[Acrobot, CyclePlan, float, np.ndarray, np.ndarray], Any]
"""Builds the phase-A controller from (robot, plan, touchdown time, q+, v+)."""


class GaitController:
    """The controllers of one cycle in turn, behind the simulator's controller interface.

    Stance sub-phases are switched on time (phase B ends at x_pl, t_pl of the phase-B plan, and
    the lift-off stance follows; phase A lasts T_a + t_hold); the lift-off, flight and the
    touchdown are physical events (``on_event``).

    Args:
        robot: the controllers' model.
        plan: the cycle plan.
        phase_a: builds the phase-A controller at each touchdown.
    """

    def __init__(self, robot: Acrobot, plan: CyclePlan, phase_a: PhaseAFactory) -> None:
        self.robot = robot
        self.plan = plan
        self.phase_a = phase_a
        # the flight flies the path the lift-off's L_d was computed for (the same planner)
        self.planner = plan.targets.flight_planner(robot)
        self.flight = FlightController(robot, plan.targets.theta_td, self.planner)
        self.schedule: list[tuple[float, str, Any]] = []
        self.log: list[tuple[float, str]] = []

    def start_phase_b(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Phase B from (q, v) near x_eq at time t, then the lift-off stance (the same planned
        stance, re-planned from (q, v) if it is off the plan's start)."""
        targets = self.plan.targets
        phase_b = ForwardPhaseBController(
            self.robot, self.plan.phase_b, t_start=t, phi_d=targets.phi_d, planner=self.planner
        )
        phase_b.start(q, v)
        self.flight = FlightController(self.robot, self.plan.targets.theta_td, self.planner)
        self.schedule = [(t, "phase_b", phase_b), (phase_b.t_pl, "liftoff", phase_b)]
        self.log += [(t, "phase_b"), (phase_b.t_pl, "liftoff")]

    def start_phase_a(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Phase A (and its balance) from the post-impact state (q, v) at time t."""
        self.schedule = [(t, "phase_a", self.phase_a(self.robot, self.plan, t, q, v))]
        self.log.append((t, "phase_a"))

    def stance_phase(self, t: float) -> tuple[str, Any]:
        """(name, controller) of the stance sub-phase at time t."""
        if not self.schedule:
            raise PlanningError("gait controller used before start_phase_a/start_phase_b")
        current = self.schedule[0]
        for entry in self.schedule:
            if entry[0] <= t:
                current = entry
        return current[1], current[2]

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        if phase == "flight":
            return self.flight.torque(t, q, v, phase)
        return self.stance_phase(t)[1].torque(t, q, v, phase)

    def on_event(self, event: Event) -> None:
        self.flight.on_event(event)


@dataclass
class CycleMetrics:
    """What one cycle achieved (angles in degrees, as shown to users).

    Attributes:
        index: cycle number (0 first).
        t_start: start of phase B [s].
        t_liftoff: lift-off time [s] (nan if none).
        t_touchdown: touchdown time [s] (nan if none).
        t_end: end of the cycle (end of phase A and the balance) [s].
        liftoff_direction_error: atan2(zdot_com, xdot_com) - phi_d at lift-off [deg].
        momentum_error: L - L_d at lift-off, L_d exact for the actual lift-off state [kg m^2/s].
        momentum_error_relative: (L - L_d) / |L_d| [-].
        touchdown_error: (theta1, theta2) - theta_td at touchdown [deg].
        impulse: touchdown impulse (Lambda_x, Lambda_z) [N s].
        lambda_z_min: smallest lam_z of each stance sub-phase [N].
        friction_ratio_max: largest |lam_x| / lam_z of each stance sub-phase, over samples
            with lam_z >= 5 % of the weight [-].
        peak_torque: largest |tau| [N m].
        motor_energy: integral of |tau theta2dot| dt [J].
        advance: foot displacement along x from the cycle's start to its end [m].
        average_speed: advance / cycle duration [m/s].
        com_height_peaks: local maxima of the CoM height over the cycle.
        outcome: "ok" or the event that ended the run.
    """

    index: int
    t_start: float
    t_liftoff: float = math.nan
    t_touchdown: float = math.nan
    t_end: float = math.nan
    liftoff_direction_error: float = math.nan
    momentum_error: float = math.nan
    momentum_error_relative: float = math.nan
    touchdown_error: tuple[float, float] = (math.nan, math.nan)
    impulse: tuple[float, float] = (math.nan, math.nan)
    lambda_z_min: dict[str, float] = field(default_factory=dict)
    friction_ratio_max: dict[str, float] = field(default_factory=dict)
    peak_torque: float = math.nan
    motor_energy: float = math.nan
    advance: float = math.nan
    average_speed: float = math.nan
    com_height_peaks: int = 0
    outcome: str = "ok"

    def to_json(self) -> dict[str, Any]:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass
class GaitResult:
    """A simulated gait: the whole trajectory, the per-cycle metrics and the plan."""

    trajectory: Trajectory
    cycles: list[CycleMetrics]
    plan: CyclePlan
    sub_phases: list[tuple[float, str]]

    def sample_labels(self) -> np.ndarray:
        """For each trajectory sample: "flight", or its stance sub-phase ("phase_b",
        "liftoff", "phase_a")."""
        return sub_phase_labels(self.trajectory, self.sub_phases)

    def summary(self) -> dict[str, Any]:
        """JSON-ready summary (``summary.json``)."""
        plan = self.plan
        return {
            "targets": {
                "phi_d_deg": math.degrees(plan.targets.phi_d),
                "theta_td_deg": [math.degrees(a) for a in plan.targets.theta_td],
                "t_a": plan.targets.t_a,
                "t_hold": plan.targets.t_hold,
                "mu": plan.targets.mu,
            },
            "plan": {
                "T_b": plan.phase_b.t_pl,
                "t_liftoff_planned": plan.phase_b.t_lo,
                "torque_duration": plan.phase_b.duration,
                "torque_coefficients": list(map(float, plan.phase_b.coefficients)),
                "lambda_z_margin_phase_b": plan.phase_b.lambda_margin,
                "friction_ratio_phase_b": plan.phase_b.friction_ratio,
                "peak_torque_planned": plan.phase_b.peak_torque,
                "theta_eq_deg": [math.degrees(a) for a in plan.theta_eq],
                "planning_time_s": plan.planning_time,
            },
            "cycles": [c.to_json() for c in self.cycles],
            "events": [e.to_json() for e in self.trajectory.events],
        }


def sub_phase_labels(trajectory: Trajectory, sub_phases: list[tuple[float, str]]) -> np.ndarray:
    """Label of each sample of ``trajectory``: "flight" or the stance sub-phase then active."""
    starts = np.array([s[0] for s in sub_phases])
    names = np.array([s[1] for s in sub_phases])
    index = np.clip(np.searchsorted(starts, trajectory.t, side="right") - 1, 0, None)
    return np.where(trajectory.phase == "flight", "flight", names[index])


def _cycle_metrics(
    robot: Acrobot, result_part: Trajectory, plan: CyclePlan, index: int, labels: np.ndarray
) -> CycleMetrics:
    """Metrics of one cycle from its trajectory (samples and events)."""
    from pinhop.control.flight_plan import exact_momentum

    traj, targets = result_part, plan.targets
    metrics = CycleMetrics(index=index, t_start=float(traj.t[0]), t_end=float(traj.t[-1]))
    for event in traj.events:
        if event.kind == "liftoff":
            metrics.t_liftoff = event.t
            vcom = robot.com_velocity(event.q, event.v)
            direction = math.atan2(vcom[1], vcom[0])
            metrics.liftoff_direction_error = math.degrees(direction - targets.phi_d)
            planner = targets.flight_planner(robot)
            desired = exact_momentum(robot, event.q, event.v, targets.theta_td, planner)
            momentum = robot.angular_momentum(event.q, event.v)
            metrics.momentum_error = momentum - desired
            metrics.momentum_error_relative = (momentum - desired) / abs(desired)
        elif event.kind == "touchdown":
            metrics.t_touchdown = event.t
            error = np.degrees(event.q[2:] - np.asarray(targets.theta_td))
            metrics.touchdown_error = (float(error[0]), float(error[1]))
            metrics.impulse = (float(event.info["impulse"][0]), float(event.info["impulse"][1]))
        else:
            metrics.outcome = event.kind
    weight = robot.weight
    for name in ("phase_b", "liftoff", "phase_a"):
        mask = (labels == name) & (traj.phase == "stance")
        if not mask.any():
            continue
        lam = traj.lam[mask]
        metrics.lambda_z_min[name] = float(lam[:, 1].min())
        loaded = lam[:, 1] >= 0.05 * weight
        ratio = np.abs(lam[loaded, 0]) / lam[loaded, 1] if loaded.any() else np.array([math.nan])
        metrics.friction_ratio_max[name] = float(ratio.max())
    metrics.peak_torque = float(np.abs(traj.tau).max())
    ts = np.arange(traj.t[0], traj.t[-1], 1e-3)
    qs, vs = traj.sample(ts)
    power = np.abs(np.interp(ts, traj.t, traj.tau) * vs[:, 3])
    metrics.motor_energy = float(np.trapezoid(power, ts))
    metrics.advance = float(traj.q[-1, 0] - traj.q[0, 0])
    duration = float(traj.t[-1] - traj.t[0])
    metrics.average_speed = metrics.advance / duration if duration > 0 else math.nan
    z_com = np.array([robot.com(q)[1] for q in qs])
    inner = z_com[1:-1]
    metrics.com_height_peaks = int(np.sum((inner > z_com[:-2]) & (inner >= z_com[2:])))
    return metrics


def default_phase_a(robot: Acrobot, plan: CyclePlan, t: float, q: np.ndarray, v: np.ndarray):
    """The library's phase-A controller (section 5.2.2: vault over the foot, then balance)
    from the post-impact state, aimed at phase B's theta2_eq."""
    controller = PhaseAController(
        robot,
        mu=plan.targets.mu,
        lambda_min=plan.targets.lambda_min(robot),
        theta2_target=float(plan.theta_eq[1]),
    )
    controller.start(t, q, v)
    return controller


def run_gait(
    robot: Acrobot,
    plan: CyclePlan,
    cycles: int,
    phase_a: PhaseAFactory = default_phase_a,
    progress: Callable[[str], None] | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
) -> GaitResult:
    """Simulate ``cycles`` hopping cycles from x_eq at rest, chained without any reset.

    Args:
        robot: the acrobot (simulated with its true Pinocchio dynamics; the controllers use it
            as their model too).
        plan: the cycle plan (:func:`plan_cycle`).
        cycles: number of cycles (>= 1).
        phase_a: builds the phase-A controller at each touchdown.
        progress: called with one line per phase and per cycle, e.g. ``print``.
        rtol: relative tolerance of the simulation.
        atol: absolute tolerance of the simulation.

    Returns:
        The :class:`GaitResult`; if a cycle ends in a slip, fall or inconsistent event, the run
        stops there and that cycle's ``outcome`` names the event.
    """
    if not (isinstance(cycles, int) and cycles >= 1):
        raise PlanningError(f"cycles={cycles!r}, expected an integer >= 1")
    say = progress if progress is not None else (lambda line: None)
    controller = GaitController(robot, plan, phase_a)
    q, v = plan.start_state()
    t = 0.0
    parts: list[Trajectory] = []
    metrics: list[CycleMetrics] = []
    targets = plan.targets
    options = {"world": GAIT_WORLD, "rtol": rtol, "atol": atol, "progress": say}
    for k in range(cycles):
        say(f"cycle {k + 1}/{cycles}: phase B from t = {t:.3f} s")
        controller.start_phase_b(t, q, v)
        horizon = t + plan.phase_b.t_lo + 3.0
        hop = simulate(
            robot, controller, q, v, horizon, "stance", t0=t, stop_after=("touchdown",), **options
        )
        cycle_parts = [hop]
        ended = hop.events[-1].kind if hop.events else "timeout"
        if ended == "touchdown":
            _, q, v = hop.final
            t = hop.events[-1].t
            say(f"cycle {k + 1}/{cycles}: phase A from t = {t:.3f} s")
            controller.start_phase_a(t, q, v)
            settle = simulate(
                robot, controller, q, v, t + targets.t_a + targets.t_hold, "stance", t0=t, **options
            )
            cycle_parts.append(settle)
            _, q, v = settle.final
            t = settle.t_end
            ended = settle.events[-1].kind if settle.events else "ok"
        part = Trajectory.concatenate(cycle_parts)
        parts.append(part)
        cycle = _cycle_metrics(robot, part, plan, k, sub_phase_labels(part, controller.log))
        if ended not in ("ok", "touchdown"):
            cycle.outcome = ended
        metrics.append(cycle)
        say(
            f"cycle {k + 1}/{cycles}: {cycle.outcome}; lift-off direction error "
            f"{cycle.liftoff_direction_error:+.3f} deg, L - L_d {cycle.momentum_error:+.4f}, "
            f"touchdown error ({cycle.touchdown_error[0]:+.3f}, {cycle.touchdown_error[1]:+.3f})"
            f" deg, advance {cycle.advance:.3f} m"
        )
        if cycle.outcome != "ok":
            break
    trajectory = Trajectory.concatenate(parts)
    return GaitResult(trajectory, metrics, plan, list(controller.log))
