"""The step kernels' expressions: one Dormand-Prince 5 step of the closed-form stance and flight
dynamics, and the log row the simulator needs at its end, as CasADi functions
(:mod:`pinhop.compiled` explains the whole route).
"""

from __future__ import annotations

import struct

import casadi as ca

from pinhop.robot.model import Acrobot
from pinhop.robot.symbolic import SymbolicAcrobot

__all__ = ["ADVANCE_ARGS", "DP5_A", "DP5_B", "LOG_COLUMNS", "WIDTH"]

DP5_A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
)
"""Dormand-Prince 5(4)'s stage coefficients a_ij (row i: stage i + 1)."""
DP5_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
"""Its order-5 weights b_i (no error estimate: the step is fixed)."""

LOG_COLUMNS = {
    "Y": 0,  # the state (q, v) at the step's end (8)
    "D": 8,  # its derivative under the step's torque (8): the end slope of the step's Hermite
    "LAM": 16,  # lam (eq. (6)) under the step's torque (2) [N]; 0 in flight
    "ACC0": 18,  # the generalized acceleration at zero torque (4)
    "ACC1": 22,  # ... per unit torque (4): a = a0 + a1 tau
    "LAM0": 26,  # lam at zero torque (2) [N]
    "LAM1": 28,  # ... per unit torque (2) [N/(N m)]
    "POINTS": 30,  # elbow (x, z) and tip (x, z) [m]
    "DS": 34,  # the derivative under the torque that acts after the row (8): the start slope
    "LAMS": 42,  # lam under that torque (2) [N]
    "TAU": 44,  # that torque [N m]
    "H": 45,  # the step's length [s]
    "T": 46,  # the time [s]
    "G": 47,  # the phase's event functions (up to 5; :func:`surface_parameters`)
}
"""Columns of a log row: the step entries write up to ``H``; ``retorque`` rewrites ``DS``,
``LAMS`` and ``TAU``; ``advance`` writes ``T`` and ``G``."""
WIDTH = 52
ADVANCE_ARGS = struct.Struct("@qqqPPdd")
"""The ``advance_packed`` entry's record: flight, n, steps, the event parameters' and the
rows' addresses, t, t_next (native layout: the C struct's)."""
_C = LOG_COLUMNS


def _dp5_step(f: ca.Function, y: ca.MX, tau: ca.MX, h: ca.MX) -> ca.MX:
    """One Dormand-Prince order-5 step of y' = f(y, tau) of length h [s], symbolically (each
    stage a call of f; expanded into one SX function, whose C runs 15-50 % faster here than the
    calls', for a first build of 1.3 s instead of 0.7 s)."""
    stages: list[ca.MX] = []
    for row in DP5_A:
        increment = sum((a * k for a, k in zip(row, stages, strict=False)), ca.MX.zeros(8))
        stages.append(f(y + h * increment, tau))
    return y + h * sum((b * k for b, k in zip(DP5_B, stages, strict=True)), ca.MX.zeros(8))


def _functions(robot: Acrobot) -> dict[str, ca.Function]:
    """The kernel's CasADi functions of the robot, by entry name."""
    sym = SymbolicAcrobot(robot)
    y, tau = ca.SX.sym("y", 8), ca.SX.sym("tau")
    zero2 = ca.SX.zeros(2)

    def stance(y: ca.SX, tau: ca.SX | float) -> tuple[ca.SX, ca.SX]:
        acc, lam = sym.stance(y[2:4], y[6:8], tau)
        return ca.vertcat(zero2, y[6:8], zero2, acc), lam

    def flight(y: ca.SX, tau: ca.SX | float) -> tuple[ca.SX, ca.SX]:
        acc = sym.flight(y[2:4], y[6:8], tau)
        foot = ca.vertcat(0, -sym.g) - sym.com_offset_accel(y[2:4], y[6:8], acc)
        return ca.vertcat(y[4:8], foot, acc), zero2

    functions = {}
    for name, rhs in (("stance", stance), ("flight", flight)):
        f = ca.Function(f"{name}_rhs", [y, tau], [rhs(y, tau)[0]])
        rate, lam = rhs(y, tau)
        rate0, lam0 = rhs(y, 0.0)
        points = sym.points(y[2:4]) + ca.repmat(y[:2], 2, 1)
        at_state = ca.vertcat(
            rate, lam, rate0[4:], ca.jacobian(rate[4:], tau), lam0, ca.jacobian(lam, tau),
            points, rate, lam, tau,
        )  # fmt: skip
        end = ca.Function(f"{name}_end", [y, tau], [ca.densify(at_state)])  # after Y
        ym, taum, hm = ca.MX.sym("y", 8), ca.MX.sym("tau"), ca.MX.sym("h")
        y1 = _dp5_step(f, ym, taum, hm)
        columns = ca.vertcat(y1, end(y1, taum), hm)
        step = ca.Function(f"pinhop_{name}", [ym, taum, hm], [columns])
        functions[f"{name}_step"] = step.expand()  # inlined: shared subexpressions across stages
    row = ca.SX.sym("row", _C["DS"])
    acc = row[_C["ACC0"] : _C["ACC0"] + 4] + tau * row[_C["ACC1"] : _C["ACC1"] + 4]
    lam = row[_C["LAM0"] : _C["LAM0"] + 2] + tau * row[_C["LAM1"] : _C["LAM1"] + 2]
    start = ca.vertcat(row[_C["D"] : _C["D"] + 4], acc, lam, tau)
    functions["retorque"] = ca.Function("pinhop_retorque", [row, tau], [start])
    state = ca.SX.sym("x", 4)
    acc, lam = sym.stance(state[:2], state[2:], 0.0)
    unit, lam_unit = sym.stance(state[:2], state[2:], tau)
    affine = ca.vertcat(acc, ca.jacobian(unit, tau), lam, ca.jacobian(lam_unit, tau))
    functions["stance_affine"] = ca.Function("pinhop_affine", [state], [ca.densify(affine)])
    return functions
