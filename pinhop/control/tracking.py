"""Feedback along the planned cycle: time-varying LQR on each phase, LQR at the rest.

The paper stabilises each phase's reference by "output regulation and backstepping" (sections
3.3, 4.2, 5.2) without giving the law. Its purposes are kept (lift-off with the planned
direction and momentum, touchdown in the planned posture at t_f, x_eq reached after the
touchdown) and the method is a finite-horizon discrete LQR on the linearisation of each
phase's dynamics along the plan (stance: the pinned acrobot, eq. (6); flight: the free robot
about its CoM, eqs. (4), (7)). Phase A ends in the rest's cost-to-go (it hands over to the
balance at x_eq); phase B and the flight end in a heavy weight on their end state (the release
state; the touchdown posture, which the single elbow torque reaches by the coupling of (7)).
The reference is the plan's projection onto the model's motions (the model's closed-loop
response to the plan), so that the feedback only answers the plant's difference from the
model. The linearisations come from the controller's model (:class:`SymbolicAcrobot` of the
model robot, exact derivatives), never from the plant.

The gains live on a fixed grid (``dt``); a tick interpolates the reference and the gain
linearly between grid points (on Python floats, from a table of the grid built once: the
controller's tick is a few microseconds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np
from scipy.linalg import solve_discrete_are

from pinhop.compiled.binding import CompiledFunction, compile_function
from pinhop.errors import PlanningError
from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import Acrobot
from pinhop.robot.symbolic import SymbolicAcrobot

Matrix = np.ndarray | ca.SX
Scalar = float | ca.SX

__all__ = ["SCAN_BLOCK", "LQRWeights", "PhaseTracker", "RestBalance", "linearisation"]


@dataclass(frozen=True)
class LQRWeights:
    """LQR weights of the state (theta1, theta2, theta1dot, theta2dot) and the torque.

    Attributes:
        angles: weight of each angle error [1/rad^2].
        rates: weight of each rate error [s^2/rad^2].
        torque: weight of the torque [1/(N m)^2].
        terminal: factor on the angle and rate weights at the phase's end.
    """

    angles: float = 100.0
    rates: float = 2.0
    torque: float = 0.02
    terminal: float = 100.0

    def state(self, factor: float = 1.0) -> np.ndarray:
        return factor * np.diag([self.angles, self.angles, self.rates, self.rates])


def linearisation(model: SymbolicAcrobot, kind: str) -> ca.Function:
    """The Jacobian linearisation the trackers' gains are computed on: a CasADi function
    (x, u) -> (A (4, 4), B (4, 1)) of x' = f(x, u), x = (theta1, theta2, theta1dot, theta2dot)
    and u the elbow torque, for the model's ``kind`` dynamics ("stance": the pinned acrobot,
    eq. (6); "flight": the free robot about its CoM, eqs. (4), (7)), exact derivatives."""
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    acc = model.stance(x[:2], x[2:], u)[0] if kind == "stance" else model.flight(x[:2], x[2:], u)
    f = ca.vertcat(x[2:], acc)
    return ca.Function(f"lin_{kind}", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])


def _dynamics(model: SymbolicAcrobot, kind: str, x: ca.SX, u: ca.SX) -> ca.SX:
    """x' = f(x, u) of the stance or flight dynamics, x = (theta, theta_dot)."""
    th, dth = x[:2], x[2:]
    acc = model.stance(th, dth, u)[0] if kind == "stance" else model.flight(th, dth, u)
    return ca.vertcat(dth, acc)


def _discrete(a: Matrix, b: Matrix, dt: Scalar) -> tuple[Matrix, Matrix]:
    """Second-order discretisation of x' = A x + B u over dt with u held: A (4, 4) and
    B (4, 1), numeric or symbolic."""
    eye = np.eye(4) if isinstance(a, np.ndarray) else ca.SX.eye(4)
    ad = eye + a * dt + a @ a * (dt**2 / 2)
    bd = b * dt + a @ b * (dt**2 / 2)
    return ad, bd


SCAN_BLOCK = 200
"""Grid steps per call of a tracker's scans (one compiled CasADi call runs a block of the
closed-loop rollout or of the Riccati recursion; a longer phase chains blocks)."""
Scan = CompiledFunction | ca.Function
_scans: dict[tuple[object, ...], dict[str, tuple[Scan, Scan]]] = {}


def _scan_functions(model: SymbolicAcrobot, kind: str) -> tuple[Scan, Scan]:
    """The closed-loop step and the Riccati step of a phase's dynamics, each scanned over
    ``SCAN_BLOCK`` grid steps (``mapaccum``), built once per robot (its parameters and g: every
    controller builds its own :class:`SymbolicAcrobot`) and kind, compiled to C
    (:func:`pinhop.compiled.compile_function`; CasADi's VM where no compiler is found: a
    controller's tables then take about twice as long to build).

    Closed loop: (x, columns (x_plan, u_plan, K, dt)) -> (x after each step, u of each step):
    u = u_plan - K (x - x_plan), held over dt for one classical RK4 step.
    Riccati: (P, columns (x, u, dt, Q (16, column-major), r)) -> (P after each step (4, 4 per
    step), K' of each step): the linearisation at (x, u) discretised over dt,
    K = (r + Bd' P Bd)^-1 Bd' P Ad and P <- Q + Ad' P (Ad - Bd K), symmetrised.
    """
    functions = _scans.setdefault(model.key, {})
    if kind not in functions:
        x, p = ca.SX.sym("x", 4), ca.SX.sym("p", 4, 4)
        column = ca.SX.sym("column", 10)
        x_plan, u_plan, gain, dt = column[:4], column[4], column[5:9].T, column[9]
        u = u_plan - gain @ (x - x_plan)
        k1 = _dynamics(model, kind, x, u)
        k2 = _dynamics(model, kind, x + dt / 2 * k1, u)
        k3 = _dynamics(model, kind, x + dt / 2 * k2, u)
        k4 = _dynamics(model, kind, x + dt * k3, u)
        step = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        closed = ca.Function(f"closed_loop_{kind}", [x, column], [step, u])
        column = ca.SX.sym("column", 23)
        xu, dt, q, r = column[:5], column[5], ca.reshape(column[6:22], 4, 4), column[22]
        a, b = linearisation(model, kind)(xu[:4], xu[4])
        ad, bd = _discrete(a, b, dt)
        bp = bd.T @ p
        gain = bp @ ad / (r + bp @ bd)  # one input: the linear solve is a division
        p_next = q + ad.T @ p @ (ad - bd @ gain)
        riccati = ca.Function(f"riccati_{kind}", [p, column], [0.5 * (p_next + p_next.T), gain.T])
        functions[kind] = (
            compile_function(closed.mapaccum(SCAN_BLOCK)),
            compile_function(riccati.mapaccum(SCAN_BLOCK)),
        )
    return functions[kind]


def _scan(function: Scan, start: np.ndarray, columns: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A ``SCAN_BLOCK`` scan over any number of columns: the blocks chained, the last one padded
    with copies of its last column (their results dropped). Returns (the accumulator after
    each step, side by side; the other output of each step)."""
    width, count = start.shape[1], columns.shape[1]
    accumulated, outputs = [], []
    value = start
    for first in range(0, count, SCAN_BLOCK):
        block = columns[:, first : first + SCAN_BLOCK]
        used = block.shape[1]
        if used < SCAN_BLOCK:
            block = np.hstack([block, np.repeat(block[:, -1:], SCAN_BLOCK - used, axis=1)])
        acc, out = function(value, block)
        acc, out = np.asarray(acc)[:, : used * width], np.asarray(out)[:, :used]
        accumulated.append(acc)
        outputs.append(out)
        value = acc[:, -width:]
    return np.hstack(accumulated), np.hstack(outputs)


class PhaseTracker:
    """Finite-horizon discrete LQR along one phase of a plan.

    Args:
        plan: the gait plan.
        robot: the controller's model robot (the plan's interpolant is evaluated on it).
        model: its symbolic form (the linearisations).
        name: "B", "F" or "A".
        weights: LQR weights.
        dt: grid of the gains and the reference [s].
        terminal: the cost-to-go at the phase's end (4, 4): the next phase's at its start
            (the rest's for phase A, the flight's for phase B); default ``weights.terminal``
            times the state weight.

    Attributes:
        start_cost: the cost-to-go matrix at the phase's start (4, 4), for the phase before.
    """

    def __init__(
        self,
        plan: GaitPlan,
        robot: Acrobot,
        model: SymbolicAcrobot,
        name: str,
        weights: LQRWeights,
        dt: float = 1e-3,
        terminal: np.ndarray | None = None,
    ) -> None:
        if name not in ("B", "F", "A"):
            raise PlanningError(f"phase {name!r}, expected 'B', 'F' or 'A'")
        self.name = name
        self.duration = plan.durations[name]
        count = max(2, math.ceil(self.duration / dt))
        self.dt = self.duration / count
        self.times = np.linspace(0.0, self.duration, count + 1)
        self.x_ref = plan.state(name, self.times)
        self.u_ref = np.asarray(plan.torque(name, self.times), dtype=float)
        kind = "flight" if name == "F" else "stance"
        final = weights.state(weights.terminal) if terminal is None else np.asarray(terminal)
        rollout, sweep = _scan_functions(model, kind)
        # per grid step: dt, the state weight (column-major) and the torque weight
        self._weights = np.concatenate([[self.dt], weights.state().ravel("F"), [weights.torque]])
        gains, p = self._riccati(sweep, final)
        # the collocation interpolant is not exactly a motion of the model: the reference is
        # the model's own closed-loop response to the plan (u held over each grid step, RK4),
        # and the gains are recomputed along it
        columns = np.vstack(
            [self.x_ref.T, self.u_ref[None, :], gains.T, np.full((1, count + 1), self.dt)]
        )
        states, torques = _scan(rollout, self.x_ref[:1].T, columns)
        x_ref = np.vstack([self.x_ref[:1], states.T[:-1]])
        u_ref = torques.ravel()
        if not np.all(np.isfinite(x_ref)):
            raise PlanningError(
                f"phase {name}: the model's closed-loop response to the plan diverges "
                f"(lasting {self.duration:.3f} s), expected a plan the feedback can follow"
            )
        self.x_ref, self.u_ref = x_ref, u_ref
        gains, p = self._riccati(sweep, final)
        self.gains = gains
        self.start_cost = p
        self._last = count
        # (x_ref, u_ref, K) per grid point, 9 floats, for torque()
        self._table = [tuple(row) for row in np.hstack([x_ref, u_ref[:, None], gains]).tolist()]

    def _riccati(self, sweep: Scan, final: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Gains (n, 4) and the start cost-to-go of the discrete LQR along the reference."""
        count = self.times.size
        columns = np.vstack(
            [self.x_ref.T, self.u_ref[None, :], np.repeat(self._weights[:, None], count, axis=1)]
        )
        p, gains = _scan(sweep, final, columns[:, ::-1])
        return gains.T[::-1].copy(), p[:, -4:]

    def reference(self, s: float) -> tuple[np.ndarray, float, np.ndarray]:
        """(x_ref, u_ref, K) at time s [s] into the phase (held at the ends)."""
        position = min(max(s, 0.0), self.duration) / self.dt
        k = min(int(position), self._last - 1)
        w = position - k
        x = (1 - w) * self.x_ref[k] + w * self.x_ref[k + 1]
        u = (1 - w) * self.u_ref[k] + w * self.u_ref[k + 1]
        gain = (1 - w) * self.gains[k] + w * self.gains[k + 1]
        return x, float(u), gain

    def torque(self, s: float, x: Sequence[float], rate: float = 1.0) -> float:
        """u_ref(s) - K(s) (x - x_ref(s)) [N m] at the state x (4 floats), with the linear
        interpolation of :meth:`reference`; the reference's rates times ``rate`` (the phase
        re-timed: ``rate`` seconds of the plan per second)."""
        # min(max(s, 0), duration) and min(int(position), last - 1) as comparisons: the
        # builtins' calls cost a third of this tick
        duration, last = self.duration, self._last - 1
        position = (duration if duration < s else 0.0 if s < 0.0 else s) / self.dt
        k = int(position)
        if last < k:
            k = last
        w = position - k
        c = 1 - w
        a0, a1, a2, a3, u0, k0, k1, k2, k3 = self._table[k]
        b0, b1, b2, b3, u1, m0, m1, m2, m3 = self._table[k + 1]
        x0, x1, x2, x3 = x
        return (
            c * u0
            + w * u1
            - (c * k0 + w * m0) * (x0 - (c * a0 + w * b0))
            - (c * k1 + w * m1) * (x1 - (c * a1 + w * b1))
            - (c * k2 + w * m2) * (x2 - rate * (c * a2 + w * b2))
            - (c * k3 + w * m3) * (x3 - rate * (c * a3 + w * b3))
        )


class RestBalance:
    """Infinite-horizon discrete LQR holding x_eq = (theta_eq, 0) under tau_hold (the rest).

    Args:
        plan: the gait plan (its theta_eq and tau_hold).
        model: the controller's symbolic model.
        weights: LQR weights (the terminal factor is not used).
        dt: discretisation step [s].

    Attributes:
        gain: the LQR gain (4,).
        cost: the stationary cost-to-go (4, 4), phase A's terminal cost.
    """

    def __init__(
        self, plan: GaitPlan, model: SymbolicAcrobot, weights: LQRWeights, dt: float = 1e-3
    ) -> None:
        self.x_eq = np.array([plan.theta_eq[0], plan.theta_eq[1], 0.0, 0.0])
        self.tau_hold = plan.tau_hold
        a, b = linearisation(model, "stance")(self.x_eq, self.tau_hold)
        ad, bd = _discrete(np.asarray(a), np.asarray(b), dt)
        r = np.array([[weights.torque]])
        p = solve_discrete_are(ad, bd, weights.state(), r)
        self.gain = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)[0]
        self.cost = p
        self._pairs = tuple(zip(self.gain.tolist(), self.x_eq.tolist(), strict=True))

    def torque(self, x: Sequence[float]) -> float:
        """tau_hold - K (x - x_eq) [N m] at the state x (4 floats)."""
        feedback = 0.0
        for xi, (k, xe) in zip(x, self._pairs, strict=True):
            feedback += k * (xi - xe)
        return self.tau_hold - feedback
