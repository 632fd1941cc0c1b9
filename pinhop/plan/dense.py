"""The dense check of a plan and its refinement (issue 25): a plan keeps its promises between
the knots, or it is refused.

The check samples each collocation interval of the phases checked at ``per_interval`` points
(both ends included) of the plan's interpolant (:meth:`GaitPlan.state`, :meth:`GaitPlan.torque`)
and computes every constraint group's margin there with Pinocchio: the pinned stance's lam under
the interpolated torque (the crba/nle route of :class:`pinhop.contact.PinnedStance`, not the
optimiser's model nor the compiled kernel), the elbow and tip heights by forward kinematics,
the flight's foot from the CoM's parabola. Each interval's least margin per group is located
between its samples by the parabola through the least sample and its neighbours, so that a
check at a higher density finds no lower value than the one recorded (to third order).

The refinement turns on the extra constraint points of :mod:`pinhop.plan.phases` in the
intervals whose margin lies below its tolerance (:data:`pinhop.plan.margins.TOLERANCES`), each
at the place of that interval's least margin, and re-solves warm started, up to ``rounds``
times. Why constraint points and not mesh refinement (splitting the intervals that violate):
a new mesh is a new NLP, and building one costs 1-2 s here before its first iteration (the
doubled mesh "tens of seconds", ``PlanSettings.refinements``' old note); the problem with
extra points is built once per robot and settings, and each round is one warm-started solve
(0.3-0.7 s for the cycle). The places a point is put are where the previous solution broke the
constraint most; a re-solve moves the solution, so a point already on within half a sample of
the new worst place is moved there rather than a new one turned on.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from pinhop.contact.pinned import PinnedStance
from pinhop.plan.cycle import CYCLE_PHASES
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.margins import TOLERANCES, Limits, PlanCheck
from pinhop.plan.phases import EXTRA_POINTS

__all__ = [
    "Launch",
    "PhaseMargins",
    "Placement",
    "check_plan",
    "phase_margins",
    "refine",
    "sample_times",
]

GROUPS = tuple(TOLERANCES)
_TOLERANCE = np.array([TOLERANCES[g] for g in GROUPS])
_COLUMN = {g: i for i, g in enumerate(GROUPS)}


@dataclass(frozen=True)
class Launch:
    """Where a plan's flight phase starts, relative to the take-off foot.

    Attributes:
        com: the CoM's position (2,) [m].
        com_velocity: its velocity (2,) [m/s].
    """

    com: np.ndarray
    com_velocity: np.ndarray

    @classmethod
    def of(cls, plan: GaitPlan) -> Launch:
        """The plan's own lift-off (the end of its phase B)."""
        q, v = plan.liftoff_state()
        return cls(plan.robot.com(q), plan.robot.com_velocity(q, v))


@dataclass(frozen=True)
class PhaseMargins:
    """The least margin of each constraint group in each interval of one phase.

    Attributes:
        margins: (N, G) [the group's unit], G the groups of :data:`TOLERANCES` in order; inf
            where the phase has no such constraint.
        where: (N, G) the place of that least margin as a fraction of the interval.
    """

    margins: np.ndarray
    where: np.ndarray


def sample_times(plan: GaitPlan, name: str, per_interval: int) -> np.ndarray:
    """``per_interval`` evenly spaced times in each interval of phase ``name``, and its end
    (N per_interval + 1,) [s]."""
    edges = plan.interval_edges(name)
    fill = np.arange(per_interval) / per_interval
    return np.append((edges[:-1, None] + np.diff(edges)[:, None] * fill).ravel(), edges[-1])


def _sample_margins(
    plan: GaitPlan,
    stance: PinnedStance,
    name: str,
    limits: Limits,
    t: np.ndarray,
    launch: Launch,
) -> np.ndarray:
    """The margins (S, G) at the times t [s] into phase ``name``."""
    robot = plan.robot
    x = plan.state(name, t)
    u = np.asarray(plan.torque(name, t), dtype=float)
    q = np.column_stack([np.zeros((t.size, 2)), x[:, :2]])
    v = np.column_stack([np.zeros((t.size, 2)), x[:, 2:]])
    heights = np.array([robot.points(qk)[1:, 1] for qk in q])  # elbow, tip; foot at 0
    out = np.full((t.size, len(GROUPS)), math.inf)
    out[:, _COLUMN["torque"]] = limits.torque - np.abs(u)
    out[:, _COLUMN["speed"]] = limits.speed - np.abs(x[:, 3])
    if name != "F":
        lam = stance.solve_many(q, v, u)[:, 2:]
        out[:, _COLUMN["normal_force"]] = lam[:, 1] - limits.lambda_min
        out[:, _COLUMN["friction"]] = limits.mu_c * lam[:, 1] - np.abs(lam[:, 0])
        out[:, _COLUMN["clearance"]] = heights.min(axis=1) - limits.clearance
        return out
    offsets = np.array([robot.com(qk) for qk in q])
    com_z = launch.com[1] + launch.com_velocity[1] * t - 0.5 * robot.g * t**2
    foot_z = com_z - offsets[:, 1]
    out[:, _COLUMN["foot_height"]] = foot_z
    out[:, _COLUMN["clearance"]] = foot_z + heights.min(axis=1) - limits.clearance
    # the flight's first point is the lift-off (or the measured state of a re-plan) and its
    # last the touchdown, where the foot is on the ground by construction
    out[0, [_COLUMN["foot_height"], _COLUMN["clearance"]]] = math.inf
    out[-1, _COLUMN["foot_height"]] = math.inf
    return out


def phase_margins(
    plan: GaitPlan,
    name: str,
    limits: Limits,
    per_interval: int,
    launch: Launch | None = None,
    stance: PinnedStance | None = None,
) -> PhaseMargins:
    """Each interval's least margin per group in phase ``name`` (module docstring).

    Args:
        plan: the plan (its robot's dynamics).
        name: "B", "F" or "A".
        limits: the bounds the phase was planned within.
        per_interval: samples per interval (>= 2).
        launch: where the flight starts (default the plan's lift-off).
        stance: the pinned stance to evaluate lam with (default a new one on the plan's robot;
            the crba/nle route).
    """
    n, p = plan.settings.intervals[name], per_interval
    t = sample_times(plan, name, p)
    stance = stance or PinnedStance(plan.robot, compiled=False)
    sampled = _sample_margins(plan, stance, name, limits, t, launch or Launch.of(plan))
    windows = sampled[np.arange(n)[:, None] * p + np.arange(p + 1)[None, :]]  # (N, P+1, G)
    j = np.argmin(windows, axis=1)  # (N, G)
    rows, cols = np.indices(j.shape)
    inner = np.clip(j, 1, p - 1)
    a, b, c = (windows[rows, inner + d, cols] for d in (-1, 0, 1))
    with np.errstate(invalid="ignore", divide="ignore"):
        curvature = a - 2 * b + c
        shift = np.where(curvature > 0, 0.5 * (a - c) / curvature, 0.0)
        vertex = b - 0.25 * (a - c) * shift
    inside = (j == inner) & np.isfinite(curvature) & (curvature > 0) & (np.abs(shift) <= 1)
    least = windows[rows, j, cols]
    margins = np.where(inside, np.minimum(least, vertex), least)
    where = np.where(inside, (j + shift) / p, j / p)
    return PhaseMargins(margins=margins, where=where)


def _smallest(margins: dict[str, PhaseMargins]) -> PlanCheck:
    least = np.min([m.margins.min(axis=0) for m in margins.values()], axis=0)
    return PlanCheck(**{g: float(v) for g, v in zip(GROUPS, least, strict=True)})


def check_plan(
    plan: GaitPlan,
    per_interval: int | None = None,
    limits: Limits | None = None,
    names: Sequence[str] = CYCLE_PHASES,
    launch: Launch | None = None,
) -> PlanCheck:
    """The smallest margin per constraint group on the plan's interpolant.

    Args:
        plan: the plan (its robot's dynamics).
        per_interval: samples per interval (default the settings' ``dense_check``).
        limits: the bounds (default those of the plan's command and settings).
        names: the phases checked.
        launch: where the flight starts (default the plan's lift-off).
    """
    count = per_interval or plan.settings.dense_check
    limits = limits or Limits.of(plan.robot, plan.command, plan.settings)
    stance = PinnedStance(plan.robot, compiled=False)
    return _smallest({n: phase_margins(plan, n, limits, count, launch, stance) for n in names})


class Placement:
    """The extra constraint points turned on in each phase (the NLP parameters ``R_<name>``
    and ``ON_<name>`` of :func:`pinhop.plan.phases.collocate`).

    Args:
        intervals: the phases' interval counts.
    """

    def __init__(self, intervals: dict[str, int]) -> None:
        self.places = {n: np.full((EXTRA_POINTS, k), 0.5) for n, k in intervals.items()}
        self.on = {n: np.zeros((EXTRA_POINTS, k)) for n, k in intervals.items()}

    def parameters(self) -> dict[str, np.ndarray]:
        """The NLP's parameter values."""
        return {
            **{f"R_{n}": r for n, r in self.places.items()},
            **{f"ON_{n}": on for n, on in self.on.items()},
        }

    def count(self) -> dict[str, int]:
        """The points on, per phase."""
        return {n: int(on.sum()) for n, on in self.on.items()}

    def place(self, name: str, interval: int, r: float, near: float) -> bool:
        """Hold the constraints at fraction r of ``interval``: move the point on within
        ``near`` of r there, else turn on a free point, else move the nearest one. Returns
        whether a point moved or was turned on."""
        on, places = self.on[name][:, interval] > 0, self.places[name][:, interval]
        distance = np.where(on, np.abs(places - r), math.inf)
        nearest = int(np.argmin(distance))
        if distance[nearest] >= near and not on.all():
            nearest = int(np.flatnonzero(~on)[0])
        elif abs(places[nearest] - r) < 1e-9:
            return False
        places[nearest], self.on[name][nearest, interval] = r, 1.0
        return True


def refine(
    plan: GaitPlan,
    limits: Limits,
    resolve: Callable[[dict[str, np.ndarray]], GaitPlan | None],
    say: Callable[[str], None],
    names: Sequence[str] = CYCLE_PHASES,
    launch: Launch | None = None,
) -> tuple[GaitPlan | None, PlanCheck]:
    """The plan made to pass its dense check, or None (module docstring).

    Args:
        plan: the solved plan.
        limits: the bounds its phases were planned within.
        resolve: re-solves with these extra-point parameters, warm started from the last
            solution; None if it does not converge.
        say: progress lines.
        names: the phases planned (and checked).
        launch: where the flight starts (default the plan's lift-off).

    Returns:
        (the plan with its dense margins recorded (``margins``) and its points
        (``solver["extra_points"]``), or None; the last dense margins).
    """
    settings = plan.settings
    per_interval = settings.dense_check
    points = Placement({n: settings.intervals[n] for n in names})
    stance = PinnedStance(plan.robot, compiled=False)
    for round_ in range(settings.refinements + 1):
        margins = {n: phase_margins(plan, n, limits, per_interval, launch, stance) for n in names}
        check = _smallest(margins)
        broken = check.violations()
        if not broken:
            solver = {**plan.solver, "extra_points": points.count(), "refinement_rounds": round_}
            return replace(plan, margins=check, solver=solver), check
        if round_ == settings.refinements:
            break
        moved = False
        for n, m in margins.items():
            for k, g in zip(*np.nonzero(m.margins < -_TOLERANCE), strict=True):
                moved |= points.place(n, int(k), float(m.where[k, g]), 0.5 / per_interval)
        if not moved:
            break
        on = sum(points.count().values())
        say(f"  dense check: {', '.join(broken)} broken between knots; {on} constraint points on")
        resolved = resolve(points.parameters())
        if resolved is None:
            say("  dense check: the re-solve with the constraint points did not converge")
            break
        plan = resolved
    return None, check
