"""What the gait planner is asked for (:class:`GaitCommand`) and how it plans
(:class:`PlanSettings`).

The command is the user's: a step length per cycle and an average speed (the cycle time is
then step / speed), the friction coefficient the planner assumes, optional paper targets (the
lift-off direction phi_d of section 3, the touchdown posture theta_td of section 4) imposed as
constraints, and the objective. The settings are the planner's margins inside the physical
limits (so that tracking errors and disturbances have room), the phase-duration bounds and
the collocation mesh.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from pinhop.errors import PlanningError
from pinhop.robot.model import Acrobot

__all__ = [
    "LAMBDA_MIN_FRACTION",
    "OBJECTIVES",
    "GaitCommand",
    "PlanSettings",
    "least_normal_force",
]

OBJECTIVES = ("effort", "work")
"""``effort``: least int tau^2 dt; ``work``: least motor energy int |tau theta2dot| dt
(smoothed as sqrt(p^2 + eps^2))."""


def _check(name: str, value: object, ok: bool, expected: str) -> None:
    if not ok:
        raise PlanningError(
            f"{name}={value!r}, expected {expected}", name=name, value=value, expected=expected
        )


@dataclass(frozen=True)
class GaitCommand:
    """A gait command.

    Attributes:
        step: advance of the foot per cycle [m] (0: hopping in place; negative: backwards).
        speed: average speed [m/s], step / cycle time; None lets the planner choose the cycle
            time within its bounds (required None when ``step`` is 0).
        mu: friction coefficient the planner assumes (the world's may differ).
        lambda_min: least normal force in stance [N]; None: :data:`LAMBDA_MIN_FRACTION` of the
            robot's weight (:func:`least_normal_force`).
        torque_budget: |tau| bound of the plan as a fraction of the URDF's limit.
        objective: one of :data:`OBJECTIVES`.
        phi_d: lift-off direction of the CoM velocity [rad], imposed if given (paper: 60 deg).
        theta_td: touchdown posture (theta1, theta2) [rad], imposed if given.
    """

    step: float = 1.0
    speed: float | None = 0.3
    mu: float = 1.0
    lambda_min: float | None = None
    torque_budget: float = 0.8
    objective: str = "effort"
    phi_d: float | None = None
    theta_td: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        _check(
            "step", self.step, math.isfinite(self.step) and abs(self.step) <= 10, "|step| <= 10 m"
        )
        if self.speed is not None:
            _check("speed", self.speed, self.step != 0, "None when step = 0 (hopping in place)")
            _check(
                "speed",
                self.speed,
                math.isfinite(self.speed) and self.speed * self.step > 0,
                f"a finite speed of the sign of step={self.step} [m/s], or None",
            )
        _check("mu", self.mu, math.isfinite(self.mu) and self.mu > 0, "a finite friction > 0")
        if self.lambda_min is not None:
            _check("lambda_min", self.lambda_min, self.lambda_min >= 0, "a force >= 0 [N]")
        _check(
            "torque_budget", self.torque_budget, 0 < self.torque_budget <= 1, "a fraction in (0, 1]"
        )
        _check("objective", self.objective, self.objective in OBJECTIVES, f"one of {OBJECTIVES}")
        if self.phi_d is not None:
            _check("phi_d", self.phi_d, 0 < self.phi_d < math.pi, "an angle in (0, pi) [rad]")
        if self.theta_td is not None:
            _check("theta_td", self.theta_td, len(self.theta_td) == 2, "(theta1, theta2) [rad]")

    @property
    def cycle_time(self) -> float | None:
        """step / speed [s], or None when the planner chooses it."""
        return None if self.speed is None else self.step / self.speed

    def key(self) -> dict[str, object]:
        """The command as plain data (cache keys, summaries)."""
        return asdict(self)


LAMBDA_MIN_FRACTION = 0.05
"""The default least normal force of a plan's stance: this fraction of the robot's weight."""


def least_normal_force(command: GaitCommand, robot: Acrobot) -> float:
    """The command's lam_min [N], or :data:`LAMBDA_MIN_FRACTION` of the robot's weight."""
    if command.lambda_min is None:
        return LAMBDA_MIN_FRACTION * robot.weight
    return command.lambda_min


@dataclass(frozen=True)
class PlanSettings:
    """The planner's margins, bounds and mesh.

    Attributes:
        friction_margin: |lam_x| <= friction_margin mu lam_z in stance, and for the impulse.
        clearance: elbow and tip at least this high above the ground [m].
        swing_height: the foot in flight stays above 4 h s (1 - s), s the fraction of the
            flight: h above the take-off ground at mid-flight [m].
        release_normal_force: at the release the pinned contact with the flight's first torque
            would need lam_z <= this [N] (negative).
        release_foot_acceleration: ... and the free foot accelerates upward at least this
            [m/s^2].
        touchdown_speed: the foot descends at least this fast at the touchdown [m/s] (a
            grazing touchdown makes its time, and so the advance, sensitive to small posture
            errors: at 0.1 m/s a 1 mm height error moves it by 10 ms).
        torque_rate: bound on the torque's rate of change within a phase [N m/s] (the torque
            may step only at the release and at the touchdown).
        durations: (low, high) [s] of phase B, flight, phase A and the rest at x_eq.
        intervals: collocation intervals of phase B, flight and phase A.
        mesh_ramp: the intervals next to the release (end of phase B), after the touchdown
            and before the rest (both ends of phase A), where the torque and lam change
            fastest, are graded: the k-th interval from that end is min(1, k / mesh_ramp) of
            the others' width (1: a uniform mesh; the flight is always uniform). See
            :meth:`interval_fractions`.
        normal_force_margin: the plan's stance keeps lam_z >= lam_min + this [N] (the
            controllers and the checks keep lam_min): where lam_z is small the cone's own
            margin, (1 - friction_margin) mu lam_z, is a fraction of a newton, less than a
            1 ms held torque or a tracking error moves lam_x.
        dense_check: samples per interval where every plan's constraints are checked on its
            interpolant (:mod:`pinhop.plan.dense`; issue 25 asks for at least 32).
        refinements: rounds of constraint points turned on where the dense check fails,
            each a warm-started re-solve (:func:`pinhop.plan.dense.refine`; the family's grid
            needed at most 3, ``benchmarks/dense_plans.py``).
        tolerance: IPOPT's tolerance.
        max_iterations: IPOPT's iteration cap per solve.
        stage_iterations: IPOPT's iteration cap per continuation stage (a stage from a solved
            neighbour converges in 20-110 iterations, seen once in 201; one that has not by
            then is taken as failed).
    """

    friction_margin: float = 0.8
    clearance: float = 0.02
    swing_height: float = 0.05
    release_normal_force: float = -0.1
    release_foot_acceleration: float = 1.0
    touchdown_speed: float = 0.5
    torque_rate: float = 1000.0
    durations: dict[str, tuple[float, float]] = field(
        default_factory=lambda: {
            "B": (0.15, 2.0),
            "F": (0.32, 1.2),
            "A": (0.3, 3.0),
            "rest": (0.2, 10.0),
        }
    )
    intervals: dict[str, int] = field(default_factory=lambda: {"B": 30, "F": 20, "A": 30})
    mesh_ramp: int = 6
    normal_force_margin: float = 1.0
    dense_check: int = 32
    refinements: int = 4
    tolerance: float = 1e-8
    max_iterations: int = 500
    stage_iterations: int = 300

    def __post_init__(self) -> None:
        _check(
            "friction_margin",
            self.friction_margin,
            0 < self.friction_margin <= 1,
            "a fraction in (0, 1]",
        )
        _check(
            "release_normal_force",
            self.release_normal_force,
            self.release_normal_force < 0,
            "< 0 N",
        )
        for name, (low, high) in self.durations.items():
            _check(f"durations[{name!r}]", (low, high), 0 <= low < high, "0 <= low < high [s]")
        for name, n in self.intervals.items():
            _check(f"intervals[{name!r}]", n, isinstance(n, int) and n >= 4, "an integer >= 4")
        _check(
            "mesh_ramp",
            self.mesh_ramp,
            isinstance(self.mesh_ramp, int) and 1 <= self.mesh_ramp <= min(self.intervals.values()),
            "an integer from 1 to the fewest intervals of a phase",
        )
        _check(
            "normal_force_margin",
            self.normal_force_margin,
            math.isfinite(self.normal_force_margin) and self.normal_force_margin >= 0,
            "a force >= 0 [N]",
        )

    def interval_fractions(self, name: str) -> np.ndarray:
        """Widths of phase ``name``'s collocation intervals as fractions of its duration
        (they sum to 1): graded towards the release at the end of phase B and at both ends
        of phase A, uniform in the flight."""
        n = self.intervals[name]
        ramp = np.minimum(1.0, np.arange(1, n + 1) / self.mesh_ramp)
        widths = {"B": ramp[::-1], "F": np.ones(n), "A": np.minimum(ramp, ramp[::-1])}[name]
        return widths / widths.sum()

    def key(self) -> dict[str, object]:
        """The settings as plain data (cache keys)."""
        return asdict(self)
