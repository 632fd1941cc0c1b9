"""What a gait run achieved: each cycle's metrics beside its plan (:class:`CycleMetrics`) and the
run's result (:class:`GaitResult`).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from pinhop.contact.pinned import PinnedStance
from pinhop.gait.jobs import JobRecord
from pinhop.gait.misses import Miss
from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import Acrobot, AcrobotParams
from pinhop.sim.trajectory import Trajectory
from pinhop.world import World

__all__ = ["CycleMetrics", "GaitResult"]
_SAMPLE = 1e-3  # [s] dense sampling of a cycle's stance for its contact metrics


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
        friction_ratio_max: the largest |lam_x| / lam_z over the cycle's stance: at the log's
            samples (a tick's with its new torque), on 1 ms of the dense output, and at each
            sample under the torque held until it (the value just before a tick); at a
            release the values before the torque step.
        lambda_z_min: the smallest lam_z over the same samples [N].
        peak_torque: largest |tau| [N m]; motor_energy: int |tau theta2dot| dt [J].
        peak_rate: largest |theta2dot| [rad/s] (a hard limit: the URDF's velocity limit).
        elbow_clearance_min, tip_clearance_min: the smallest height of the elbow and the tip
            above the ground under each, at the log's samples [m].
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
    peak_rate: float = math.nan
    elbow_clearance_min: float = math.nan
    tip_clearance_min: float = math.nan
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
        jobs: the controller's slow jobs (:class:`pinhop.gait.jobs.JobRecord`), in order.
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
    jobs: list[JobRecord] = field(default_factory=list)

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
            "jobs": [asdict(job) for job in self.jobs],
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
    before = stance[1:] & (part.phase[:-1] == "stance")
    held = _held_forces(plant, part, np.flatnonzero(before) + 1)
    forces = np.vstack([lam, dense, held])
    if forces.size:
        m.lambda_z_min = float(forces[:, 1].min())
        positive = forces[:, 1] > 0
        ratio = np.abs(forces[:, 0]) / np.where(positive, forces[:, 1], np.nan)
        m.friction_ratio_max = float(np.nanmax(ratio)) if positive.any() else math.inf
    m.peak_torque = float(np.abs(part.tau).max())
    m.peak_rate = float(np.abs(part.v[:, 3]).max())
    points = np.array([plant.points(q) for q in part.q])
    ground = np.vectorize(world.ground.height)
    m.elbow_clearance_min = float(np.min(points[:, 1, 1] - ground(points[:, 1, 0])))
    m.tip_clearance_min = float(np.min(points[:, 2, 1] - ground(points[:, 2, 0])))
    power = np.abs(part.tau * part.v[:, 3])
    m.motor_energy = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(part.t)))
    m.misses = [asdict(x) for x in misses if m.t_start <= x.t <= m.t_end]
    return m


def _held_forces(plant: Acrobot, part: Trajectory, samples: np.ndarray) -> np.ndarray:
    """lam of the plant at the log's ``samples`` (indices, each after a stance sample) under
    the torque logged at the sample before: the force just before a tick changes the torque
    (the log's tick sample carries the new torque's)."""
    if not samples.size:
        return np.zeros((0, 2))
    stance = PinnedStance(plant)
    return stance.solve_many(part.q[samples], part.v[samples], part.tau[samples - 1])[:, 2:]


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
