"""What a plan promises between its knots: the bounds of its constraint groups
(:class:`Limits`), the smallest margin of each group on the interpolant (:class:`PlanCheck`)
and the tolerances within which a plan passes its dense check (:data:`TOLERANCES`, issue 25).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from pinhop.plan.command import GaitCommand, PlanSettings
from pinhop.plan.cycle import command_parameters
from pinhop.robot.model import Acrobot

__all__ = ["TOLERANCES", "Limits", "PlanCheck"]

TOLERANCES = {
    "normal_force": 0.01,  # [N]
    "friction": 0.01,  # [N]
    "clearance": 5e-4,  # [m]
    "foot_height": 5e-4,  # [m]
    "torque": 1e-3,  # [N m]
    "speed": 1e-3,  # [rad/s]
}
"""How far below zero a margin on the interpolant may lie and the plan still pass (issue 25:
0.5 mm of clearance, 0.01 N of force, 1e-3 N m and 1e-3 rad/s): the knots hold to IPOPT's
tolerance, the interpolant between them to these."""


@dataclass(frozen=True)
class Limits:
    """The bounds a plan's phases were planned within (what its NLP constrained).

    Attributes:
        lambda_min: the least normal force of the plan's stance, lam_min plus the settings'
            normal-force margin [N].
        mu_c: the planning cone, |lam_x| <= mu_c lam_z.
        clearance: elbow and tip at least this high [m].
        torque: the torque budget [N m].
        speed: the elbow's speed limit [rad/s].
    """

    lambda_min: float
    mu_c: float
    clearance: float
    torque: float
    speed: float

    @classmethod
    def of(cls, robot: Acrobot, command: GaitCommand, settings: PlanSettings) -> Limits:
        """The bounds the cycle problem gives ``command`` under ``settings``."""
        p = command_parameters(robot, command, settings)
        return cls(
            lambda_min=float(p["lambda_min"]),
            mu_c=float(p["mu_c"]),
            clearance=settings.clearance,
            torque=float(p["torque_bound"]),
            speed=robot.velocity_limit,
        )


@dataclass(frozen=True)
class PlanCheck:
    """The smallest margin of each constraint group on a plan's interpolant (Pinocchio's lam
    under the interpolated torque; :func:`pinhop.plan.dense.check_plan`); inf where no phase
    checked has the group.

    Attributes:
        normal_force: least lam_z - lam_min (the plan's, margin included) in stance [N].
        friction: least mu_c lam_z - |lam_x| in stance [N].
        clearance: least height of elbow and tip above the clearance [m].
        foot_height: least height of the foot above the ground inside the flight [m] (the
            planner also keeps it above the swing profile 4 h s (1 - s) at its points, but that
            profile cannot hold right after a release: the foot leaves the ground at rest and
            rises as a t^2 / 2 while the profile rises as 4 h t / T_F; the ground is the
            physical promise).
        torque: least budget - |tau| [N m].
        speed: least speed limit - |theta2dot| [rad/s].
    """

    normal_force: float
    friction: float
    clearance: float
    foot_height: float
    torque: float
    speed: float

    def violations(self, tolerances: dict[str, float] | None = None) -> list[str]:
        """Names of the margins below -tolerance (default :data:`TOLERANCES`)."""
        tolerances = TOLERANCES if tolerances is None else tolerances
        return [name for name, value in asdict(self).items() if value < -tolerances[name]]

    def to_json(self) -> dict[str, float | None]:
        """The margins as plain data (None for inf: JSON has no infinity)."""
        return {k: (v if math.isfinite(v) else None) for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, data: dict[str, float | None]) -> PlanCheck:
        """A check from :meth:`to_json`'s data."""
        return cls(**{k: (math.inf if v is None else float(v)) for k, v in data.items()})
