"""The stance QP's closed-form parts: the pinned stance's lambda and accelerations affine in the
torque (:func:`stance_affine`), the interval of torques that keep the contact
(:class:`TorqueInterval`), and the QP's result and error types (:mod:`pinhop.control.qp`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import NamedTuple, cast

import numpy as np
import proxsuite

from pinhop.contact.pinned import pinned_affine
from pinhop.errors import SolverError
from pinhop.robot.model import NQ, Acrobot

__all__ = [
    "QPProblem",
    "QPSolution",
    "SolverError",
    "StanceAffine",
    "TorqueInterval",
    "stance_affine",
]
_NZ = NQ + 3
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
_TAU = NQ
_LAM_X = NQ + 1
_LAM_Z = NQ + 2
_FLOAT64 = np.dtype(np.float64)


@dataclass(frozen=True)
class StanceAffine:
    """The stance dynamics as an affine map of the torque: vdot = a0 + a1 tau, lam = l0 + l1 tau.

    Attributes:
        a0: acceleration at zero torque (4,) [m/s^2, rad/s^2].
        a1: acceleration per unit torque (4,) [1/(kg m^2)].
        l0: contact force at zero torque (2,) [N].
        l1: contact force per unit torque (2,) [N/(N m)].
    """

    a0: np.ndarray
    a1: np.ndarray
    l0: np.ndarray
    l1: np.ndarray


class QPProblem(NamedTuple):
    """The data of the stance QP proxsuite last solved, in the order of proxsuite's
    ``init(H, g, A, b, C, l, u)``: minimise 1/2 z' H z + g' z subject to A z = b and
    l <= C z <= u, z = (vdot, tau, lam) (:attr:`pinhop.control.qp.StanceQP.problem`; e.g.
    to solve it again with other settings).

    Attributes:
        hessian: H (7, 7).
        gradient: g (7,).
        equality: A (6, 7), the stance dynamics and the foot's rows.
        rhs: b (6,).
        inequality: C (rows, 7), in the order of the workspace's bound names.
        lower: l (rows,).
        upper: u (rows,).
    """

    hessian: np.ndarray
    gradient: np.ndarray
    equality: np.ndarray
    rhs: np.ndarray
    inequality: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


def stance_affine(robot: Acrobot, q: np.ndarray, v: np.ndarray) -> StanceAffine:
    """Solve eq. (6) for vdot and lam as affine functions of the elbow torque, by the pinned
    stance's closed form (:func:`pinhop.contact.pinned.pinned_affine` on Pinocchio's M and h;
    the base accelerations are 0).

    Args:
        robot: the acrobot.
        q: configuration (4,), foot on the ground.
        v: velocity (4,), foot at rest.
    """
    q = robot.check_q(q)
    v = robot.check_v(v)
    a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = pinned_affine(
        robot.mass_matrix(q).tolist(), robot.bias(q, v).tolist()
    )
    return StanceAffine(
        a0=np.array([0.0, 0.0, a0_1, a0_2]),
        a1=np.array([0.0, 0.0, b_1, b_2]),
        l0=np.array([l0_x, l0_z]),
        l1=np.array([l1_x, l1_z]),
    )


@dataclass(frozen=True)
class TorqueInterval:
    """The torques for which every inequality of the QP holds, [low, high] [N m].

    Attributes:
        low: smallest feasible torque [N m].
        high: largest feasible torque [N m].
        per_bound: the interval each bound alone allows, keyed by :data:`BOUND_NAMES`.
    """

    low: float
    high: float
    per_bound: dict[str, tuple[float, float]]

    @property
    def empty(self) -> bool:
        return self.low > self.high


def _intersect(
    lines: Iterable[tuple[float, float]], low: float, high: float, scale: float
) -> tuple[float, float]:
    """The torques in [low, high] with c0 + c1 tau >= 0 for every (c0, c1) of ``lines``, as
    (low, high) (empty: low > high); a line with |c1| <= 1e-14 scale holds everywhere if
    c0 >= -1e-12 scale, else nowhere. Plain float comparisons (no ``min``/``max`` calls):
    this runs at every stance tick."""
    tiny = 1e-14 * scale
    for c0, c1 in lines:
        if c1 > tiny:
            root = -c0 / c1
            if root > low:
                low = root
        elif c1 < -tiny:
            root = -c0 / c1
            if root < high:
                high = root
        elif c0 < -1e-12 * scale:
            return math.inf, -math.inf
    return low, high


@dataclass(frozen=True)
class QPSolution:
    """Result of one :meth:`StanceQP.solve`.

    Attributes:
        vdot: generalized acceleration (4,) [m/s^2, rad/s^2].
        tau: elbow torque [N m].
        lam: contact force of the ground on the robot (lam_x, lam_z) [N].
        output_acceleration: achieved j_k vdot + jdot_k v for each output row.
        active: names (from :data:`BOUND_NAMES`) of the inequalities at their bound.
        interval: the closed-form feasible torque interval at this state.
        iterations: proxsuite iterations of this (warm-started) solve.
    """

    vdot: np.ndarray
    tau: float
    lam: np.ndarray
    output_acceleration: np.ndarray
    active: tuple[str, ...]
    interval: TorqueInterval
    iterations: int


def _state(
    robot: Acrobot, q: np.ndarray | list[float], v: np.ndarray | list[float]
) -> tuple[list[float], list[float]]:
    """(q, v) as two lists of 4 floats: two lists of 4 finite floats as they are, two finite
    float arrays of shape (4,) by one ``tolist`` each, anything else through
    ``robot.check_q`` and ``robot.check_v`` (which raise on bad input)."""
    if type(q) is list and type(v) is list:
        if len(q) == len(v) == NQ:
            try:
                if math.isfinite(sum(q) + sum(v)):
                    return q, v
            except TypeError:
                pass
    elif (
        type(q) is np.ndarray
        and type(v) is np.ndarray
        and q.dtype is _FLOAT64
        and v.dtype is _FLOAT64
        and q.shape == v.shape == (NQ,)
    ):
        values: tuple[list[float], list[float]] = (q.tolist(), v.tolist())
        if math.isfinite(sum(values[0]) + sum(values[1])):
            return values
    # the checks take any array-like (np.asarray inside)
    return robot.check_q(cast(np.ndarray, q)).tolist(), robot.check_v(cast(np.ndarray, v)).tolist()
