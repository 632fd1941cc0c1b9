"""proxsuite's route of the stance QP, where a bound binds: the dense problem set up on the QP's
workspace, warm started from the closed-form optimum and its multipliers
(:class:`pinhop.control.qp.StanceQP` delegates to these).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import proxsuite

from pinhop.control.qp.terms import (
    _LAM_X,
    _LAM_Z,
    _SOLVED,
    _TAU,
    SolverError,
    TorqueInterval,
)
from pinhop.robot.model import NQ

if TYPE_CHECKING:
    from pinhop.control.qp.solver import StanceQP


def solve_proxsuite(
    qp: StanceQP,
    q: np.ndarray,
    v: np.ndarray,
    rows: np.ndarray,
    task: list[float],
    affine: tuple[float, ...],
    interval: TorqueInterval,
) -> proxsuite.proxqp.dense.Results:
    """proxsuite's solve, warm started from the closed form; its results if solved."""
    stance = qp._stance
    qp._set_problem(stance.mass, stance.bias, rows, task)
    qp._qp.solve(*qp._kkt_guess(affine, interval, task, stance.mass))
    res = qp._qp.results
    info = res.info
    if info.status != _SOLVED:
        raise SolverError(
            f"proxsuite status {info.status} after {info.iter} iterations at q={q}, v={v} "
            f"(feasible torques [{interval.low}, {interval.high}] N m), expected PROXQP_SOLVED"
        )
    return res


def set_problem(
    qp: StanceQP,
    mass: np.ndarray,
    bias: np.ndarray,
    rows: np.ndarray,
    task: list[float],
) -> None:
    """Update H, g, A, b in place and hand them to proxsuite (init once, then update).

    Only the M block of A and the h block of b change with the state (the foot Jacobian is
    the constant [I2 0] with zero drift, :class:`pinhop.contact.pinned.PinnedStance`); H changes
    only with the output rows.
    """
    hessian = None
    key = rows.tobytes()
    if key != qp._rows_key:
        qp._rows_key = key
        hessian = qp._hessian
        hessian[:NQ, :NQ] = (rows.T * qp.weights) @ rows
        hessian[:NQ, :NQ] += qp.regularization * np.eye(NQ)
    # g[:4] = sum_k w_k (jdot_k v - xi_ddot_d,k) j_k
    k = qp.n_outputs
    gradient = [0.0] * NQ
    for i, w in enumerate(qp._weight_list):
        c = w * (task[4 * k + i] - task[5 * k + i])
        for j in range(NQ):
            gradient[j] += c * task[4 * i + j]
    qp._gradient[:NQ] = gradient
    qp._eq[:NQ, :NQ] = mass
    np.negative(bias, out=qp._rhs[:NQ])
    if qp._initialised:
        qp._qp.update(H=hessian, g=qp._gradient, A=qp._eq, b=qp._rhs)
    else:
        qp._qp.init(qp._hessian, qp._gradient, qp._eq, qp._rhs, qp._c, qp._l, qp._u)
        qp._initialised = True


def reduced(
    qp: StanceQP, affine: tuple[float, ...], task: list[float]
) -> tuple[float, float, list[tuple[float, list[float], float, float]]]:
    """The objective on the line the equalities leave: f'(tau) = den tau + num, and each
    output's (w_k, j_k, e0_k, e1_k) with the output error e_k = e0_k + e1_k tau
    (:meth:`_kkt_guess`)."""
    a0_1, a0_2, b_1, b_2 = affine[:4]
    k = qp.n_outputs
    errors = []
    for i, w in enumerate(qp._weight_list):
        row = task[4 * i : 4 * i + 4]
        c = task[4 * k + i] - task[5 * k + i]
        errors.append((w, row, row[2] * a0_1 + row[3] * a0_2 + c, row[2] * b_1 + row[3] * b_2))
    num, den = qp._regularization(affine)
    for w, _, e0, e1 in errors:
        num += w * e1 * e0
        den += w * e1 * e1
    return num, den, errors


def regularization(qp: StanceQP, affine: tuple[float, ...]) -> tuple[float, float]:
    """eps/2 |z(tau)|^2's part of f'(tau) = den tau + num: (num, den)."""
    a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = affine
    eps = qp.regularization
    return (
        eps * (b_1 * a0_1 + b_2 * a0_2 + l1_x * l0_x + l1_z * l0_z),
        eps * (b_1 * b_1 + b_2 * b_2 + 1.0 + l1_x * l1_x + l1_z * l1_z),
    )


def kkt_guess(
    qp: StanceQP,
    affine: tuple[float, ...],
    interval: TorqueInterval,
    task: list[float],
    mass: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The optimum (x, y, z) in closed form, in proxsuite's convention
    H x + g + A^T y + C^T z = 0 (z > 0 at an upper bound, < 0 at a lower one).

    On the line z(tau) = z0 + z1 tau that the equalities leave, the objective is
    f(tau) = 1/2 sum_k w_k (e0_k + e1_k tau)^2 + eps/2 |z0 + z1 tau|^2 with e_k the output
    error; its minimiser clipped to the interval is the optimum. Along z1 (A z1 = 0)
    stationarity reads f'(tau) + (C z1)_i z_i = 0 for the binding row i; the other rows
    give y, with A^T y = (M y1 + E^T y2, -y1[3], -y1[:2]) for E = [I2 0].

    Args:
        affine: :meth:`pinhop.contact.pinned.PinnedStance.affine` at the state.
        interval: the feasible torques (not empty).
        task: the output rows (row-major), drifts and desired accelerations as one list.
        mass: M(q).
    """
    a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = affine
    eps, mu = qp.regularization, qp.mu
    num, den, errors = qp._reduced(affine, task)
    free = -num / den
    low, high = interval.low, interval.high
    tau = low if free < low else high if free > high else free
    dd1, dd2 = a0_1 + b_1 * tau, a0_2 + b_2 * tau
    lam_x, lam_z = l0_x + l1_x * tau, l0_z + l1_z * tau
    # H x + g
    r = [0.0, 0.0, eps * dd1, eps * dd2, eps * tau, eps * lam_x, eps * lam_z]
    for w, row, e0, e1 in errors:
        we = w * (e0 + e1 * tau)
        for j in range(NQ):
            r[j] += we * row[j]
    z = [0.0] * qp._c.shape[0]
    if tau != free:
        side = 0 if tau == low else 1
        name = next(n for n, b in interval.per_bound.items() if b[side] == tau)
        bound = qp._bound_names.index(name)
        # (C z1)_i and C_i^T for the rows of BOUND_NAMES: lam_z; lam_x - mu lam_z;
        # -lam_x - mu lam_z; tau
        if name == "lambda_min":
            z[bound] = -(den * tau + num) / l1_z
            r[_LAM_Z] += z[bound]
        elif name == "friction_forward":
            z[bound] = -(den * tau + num) / (l1_x - mu * l1_z)
            r[_LAM_X] += z[bound]
            r[_LAM_Z] -= mu * z[bound]
        elif name == "friction_backward":
            z[bound] = -(den * tau + num) / (-l1_x - mu * l1_z)
            r[_LAM_X] -= z[bound]
            r[_LAM_Z] -= mu * z[bound]
        else:
            z[bound] = -(den * tau + num)
            r[_TAU] += z[bound]
    # A^T y = -r
    m = mass.tolist()
    y3 = r[_TAU]
    y0, y1 = r[_LAM_X], r[_LAM_Z]
    y2 = (-r[2] - m[2][0] * y0 - m[2][1] * y1 - m[2][3] * y3) / m[2][2]
    y = [
        y0,
        y1,
        y2,
        y3,
        -r[0] - (m[0][0] * y0 + m[0][1] * y1 + m[0][2] * y2 + m[0][3] * y3),
        -r[1] - (m[1][0] * y0 + m[1][1] * y1 + m[1][2] * y2 + m[1][3] * y3),
    ]
    x = [0.0, 0.0, dd1, dd2, tau, lam_x, lam_z]
    return np.array(x), np.array(y), np.array(z)
