"""Pushes: impulses applied at the centre of mass, a simulator input (issue 11, category b).

A push P = (P_x, P_z) [N s] at the CoM changes the velocity at once. In flight

    M (v+ - v-) = J_com^T P,

so the linear momentum changes by P and the angular momentum about the CoM not at all. In
stance the foot's contact answers through the impact law of the touchdown: an impulse Lambda of
the ground at the foot keeps the foot at rest,

    M (v+ - v-) = J_com^T P + J^T Lambda,    J v+ = 0,

so the linear momentum changes by P + Lambda and the angular momentum about the foot by the
moment of P about it. If that needs Lambda_z < 0 the ground cannot hold the foot: it is
released (the free impulse, Lambda = 0) and the robot flies (the gait takes it for an
unplanned flight: :mod:`pinhop.gait`). If |Lambda_x| > mu Lambda_z the foot slips (the
simulator ends the run with a ``slip`` event).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.contact.laws import ContactCheck, check_contact_force, foot_jacobian
from pinhop.errors import StateError
from pinhop.robot.model import Acrobot

__all__ = ["Push", "PushResponse", "push_response"]


@dataclass(frozen=True)
class Push:
    """An impulse at the CoM at one instant.

    Attributes:
        t: time [s].
        impulse: (P_x, P_z) [N s], world axes.

    Raises:
        StateError: a non-finite time or impulse, or an impulse that is not two numbers.
    """

    t: float
    impulse: tuple[float, float]

    def __post_init__(self) -> None:
        try:
            impulse = tuple(float(p) for p in self.impulse)
            t = float(self.t)
        except (TypeError, ValueError):
            raise StateError(
                f"Push(t={self.t!r}, impulse={self.impulse!r}), expected a time [s] and "
                "(P_x, P_z) [N s]",
                name="Push",
                value=(self.t, self.impulse),
                expected="a time [s] and (P_x, P_z) [N s]",
            ) from None
        if len(impulse) != 2 or not all(math.isfinite(p) for p in (t, *impulse)):
            raise StateError(
                f"Push(t={self.t!r}, impulse={self.impulse!r}), expected a finite time [s] and "
                "two finite components (P_x, P_z) [N s]",
                name="Push",
                value=(self.t, self.impulse),
                expected="a finite time [s] and two finite components (P_x, P_z) [N s]",
            )
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "impulse", impulse)


@dataclass(frozen=True)
class PushResponse:
    """The velocity jump of a push.

    Attributes:
        v_plus: velocity after the push (4,).
        contact_impulse: impulse of the ground on the foot (Lambda_x, Lambda_z) [N s]; zero in
            flight and when the foot is released.
        released: the stance could not hold the foot (Lambda_z < 0): the robot flies.
        check: margins of the contact impulse of the pinned foot (before any release).
    """

    v_plus: np.ndarray
    contact_impulse: np.ndarray
    released: bool
    check: ContactCheck | None


def push_response(
    robot: Acrobot, q: np.ndarray, v_minus: np.ndarray, impulse: np.ndarray, phase: str, mu: float
) -> PushResponse:
    """The velocity after a push at the CoM, with the foot's contact in stance.

    Args:
        robot: the plant.
        q: configuration (4,).
        v_minus: velocity before the push (4,).
        impulse: the push (P_x, P_z) [N s].
        phase: "stance" (the foot's contact answers) or "flight".
        mu: friction coefficient the contact impulse is checked against.
    """
    mass = robot.mass_matrix(q)
    free = robot.com_jacobian(q).T @ np.asarray(impulse, dtype=float)
    dv_free = np.linalg.solve(mass, free)
    if phase == "flight":
        return PushResponse(v_minus + dv_free, np.zeros(2), False, None)
    jac = foot_jacobian(robot, q)
    kkt = np.zeros((6, 6))
    kkt[:4, :4] = mass
    kkt[:4, 4:] = -jac.T
    kkt[4:, :4] = jac
    rhs = np.concatenate([free, -jac @ v_minus])
    sol = np.linalg.solve(kkt, rhs)
    contact = sol[4:]
    check = check_contact_force(contact, mu)
    if check.pulls:
        return PushResponse(v_minus + dv_free, np.zeros(2), True, check)
    v_plus = v_minus + sol[:4]
    v_plus[:2] = 0.0  # J v+ = 0 holds to rounding: the pinned foot is at rest exactly
    return PushResponse(v_plus, contact, False, check)
