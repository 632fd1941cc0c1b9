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

from pinhop.errors import PlanningError
from pinhop.model import Acrobot
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.symbolic import SymbolicAcrobot

__all__ = ["LQRWeights", "PhaseTracker", "RestBalance"]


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


def _linearisation(model: SymbolicAcrobot, kind: str) -> ca.Function:
    """(x, u) -> (A, B) of x' = f(x, u) for the stance or flight dynamics."""
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    acc = model.stance(x[:2], x[2:], u)[0] if kind == "stance" else model.flight(x[:2], x[2:], u)
    f = ca.vertcat(x[2:], acc)
    return ca.Function(f"lin_{kind}", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])


def _closed_loop(model: SymbolicAcrobot, kind: str, dt: float, count: int) -> ca.Function:
    """(x0, x_plan, u_plan, K) -> (x_ref, u_ref) over ``count`` grid steps (columns): at each
    step u = u_plan - K (x - x_plan), held over dt for one classical RK4 step of the phase's
    dynamics; x_ref are the states after each step."""
    x, u = ca.SX.sym("x", 4), ca.SX.sym("u")
    x_plan, u_plan, gain = ca.SX.sym("x_plan", 4), ca.SX.sym("u_plan"), ca.SX.sym("gain", 1, 4)

    def f(y: ca.SX) -> ca.SX:
        th, dth = y[:2], y[2:]
        acc = model.stance(th, dth, u)[0] if kind == "stance" else model.flight(th, dth, u)
        return ca.vertcat(dth, acc)

    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    step = ca.substitute(x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), u, u_plan - gain @ (x - x_plan))
    closed = ca.Function(
        f"closed_loop_{kind}",
        [x, ca.vertcat(x_plan, u_plan, gain.T)],
        [step, u_plan - gain @ (x - x_plan)],
    )
    return closed.mapaccum(count)


def _discrete(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Second-order discretisation of x' = A x + B u over dt with u held: A (4, 4) and B
    (4, 1), or stacks of them (n, 4, 4) and (n, 4, 1)."""
    ad = np.eye(4) + a * dt + a @ a * (dt**2 / 2)
    bd = b * dt + a @ b * (dt**2 / 2)
    return ad, bd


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
        self.x_ref = plan.state(robot, name, self.times)
        self.u_ref = np.asarray(plan.torque(name, self.times), dtype=float)
        kind = "flight" if name == "F" else "stance"
        lin = _linearisation(model, kind).map(count + 1)
        final = weights.state(weights.terminal) if terminal is None else np.asarray(terminal)
        q, r = weights.state(), np.array([[weights.torque]])
        gains, p = self._riccati(lin, q, r, final)
        # the collocation interpolant is not exactly a motion of the model: the reference is
        # the model's own closed-loop response to the plan (u held over each grid step, RK4),
        # and the gains are recomputed along it
        rollout = _closed_loop(model, kind, self.dt, count + 1)
        plan_columns = np.vstack([self.x_ref.T, self.u_ref[None, :], gains.T])
        states, torques = rollout(self.x_ref[0], plan_columns)
        x_ref = np.vstack([self.x_ref[:1], np.asarray(states).T[:-1]])
        u_ref = np.asarray(torques).ravel()
        self.x_ref, self.u_ref = x_ref, u_ref
        gains, p = self._riccati(lin, q, r, final)
        self.gains = gains
        self.start_cost = p
        self._last = count
        # (x_ref, u_ref, K) per grid point as floats, for torque()
        self._table = [
            (tuple(x), float(u), tuple(g))
            for x, u, g in zip(x_ref.tolist(), u_ref.tolist(), gains.tolist(), strict=True)
        ]

    def _riccati(
        self, lin: ca.Function, q: np.ndarray, r: np.ndarray, final: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Gains (n, 4) and the start cost-to-go of the discrete LQR along the reference."""
        jac_x, jac_u = lin(self.x_ref.T, self.u_ref[None, :])
        count = self.times.size - 1
        a = np.asarray(jac_x).reshape(4, count + 1, 4).transpose(1, 0, 2)
        b = np.asarray(jac_u).T[:, :, None]
        ads, bds = _discrete(a, b, self.dt)
        gains = np.zeros((count + 1, 4))
        p = final
        for k in range(count, -1, -1):
            ad, bd = ads[k], bds[k]
            bp = bd.T @ p
            gain = (bp @ ad) / (r + bp @ bd)  # one input: the linear solve is a division
            p = q + ad.T @ p @ (ad - bd @ gain)
            p = 0.5 * (p + p.T)
            gains[k] = gain[0]
        return gains, p

    def reference(self, s: float) -> tuple[np.ndarray, float, np.ndarray]:
        """(x_ref, u_ref, K) at time s [s] into the phase (held at the ends)."""
        position = min(max(s, 0.0), self.duration) / self.dt
        k = min(int(position), self._last - 1)
        w = position - k
        x = (1 - w) * self.x_ref[k] + w * self.x_ref[k + 1]
        u = (1 - w) * self.u_ref[k] + w * self.u_ref[k + 1]
        gain = (1 - w) * self.gains[k] + w * self.gains[k + 1]
        return x, float(u), gain

    def torque(self, s: float, x: Sequence[float]) -> float:
        """u_ref(s) - K(s) (x - x_ref(s)) [N m] at the state x (4 floats), with the linear
        interpolation of :meth:`reference`."""
        position = min(max(s, 0.0), self.duration) / self.dt
        k = min(int(position), self._last - 1)
        w = position - k
        c = 1 - w
        (x0, u0, g0), (x1, u1, g1) = self._table[k], self._table[k + 1]
        feedback = 0.0
        for xi, a0, a1, k0, k1 in zip(x, x0, x1, g0, g1, strict=True):
            feedback += (c * k0 + w * k1) * (xi - (c * a0 + w * a1))
        return c * u0 + w * u1 - feedback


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
        a, b = _linearisation(model, "stance")(self.x_eq, self.tau_hold)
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
