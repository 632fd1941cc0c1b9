"""Sampled-data simulation: the controller at a fixed rate, its torque held between ticks.

The controller is called once per tick, at t_k = k / rate (k integer, the grid anchored at
t = 0), and its torque is held until the next tick (zero-order hold), across any event. Between
ticks a fixed-step explicit Runge-Kutta method integrates the plant's Pinocchio dynamics in
``substeps`` equal steps per tick, aligned with the ticks: the stance as the pinned robot (the
inner stages by ABA on the fixed-base arm, :meth:`pinhop.contact.PinnedStance.accelerations`;
the step end, with lam, by :meth:`pinhop.contact.PinnedStance.affine`), the flight by the free
robot's ABA. The method is Dormand-Prince's order-5 formula at a fixed step (no error
estimate): its seventh stage is the derivative at the step's end, which serves the events, the
log and the next step's first stage, so a step costs six evaluations. Chosen on measurement:
at 1 kHz with one step per tick, on a stance swung by a 60 N m push-off (theta2ddot up to
230 rad/s^2), classical RK4 (four evaluations) stays within 8e-9 of DOP853 at rtol 1e-13 over
40 ms and grows past 1e-8, while this method stays within 2e-12 (tests/test_sampled.py holds
it to 1e-8 and 1e-9 s over whole stance-flight-stance runs).

Events inside a step (touchdown, slip, fall, lift-off by lam_z reaching 0) are found by a sign
change of their functions between the step's ends and located by Brent's method on the step
length of the step map from the step's start (to 1e-13 s); the event is applied to that
integrated state, and the rest of the tick runs from it with the same held torque. A sign
change that comes and goes within one step is not seen (as with any step-end test). At a tick
in stance the new torque may need lam_z < 0 (a lift-off at that tick, checked for consistency
with the new torque in flight) or leave the friction cone (a slip at that tick).

The log has a sample at every step end (a tick sample carries the new torque, its acceleration
and force); the dense output is the cubic Hermite of each step from its end states and the
derivatives under that step's torque.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from pinhop.contact import PinnedStance
from pinhop.errors import SimulationError
from pinhop.hybrid import (
    HYSTERESIS_LAM,
    HYSTERESIS_Z,
    Controller,
    checked_torque,
    handle_event,
    handle_push,
    record_event,
    stance_start,
)
from pinhop.model import Acrobot
from pinhop.push import Push
from pinhop.trajectory import Event, Segment, Trajectory, constant_dense, hermite_dense
from pinhop.world import World

__all__ = ["simulate_sampled"]

_TICK_TOL = 1e-12  # [s] an event this close before a tick is taken as at the tick
_XTOL = 1e-13  # [s] event location tolerance of Brent's method


class _Plant:
    """The plant's Pinocchio kernels on Python floats, with preallocated arrays for Pinocchio.

    Flight state: y = (q, v), 8 floats; stance state: y = (theta1, theta2, theta1dot,
    theta2dot), the foot fixed. ``*_stage`` give dy/dt alone (the inner Runge-Kutta stages),
    ``*_end`` give (dy/dt, lam_x, lam_z) at a step's end (events, log, next first stage).
    """

    def __init__(self, robot: Acrobot, world: World) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.pinned = PinnedStance(robot)
        self.accelerations = self.pinned.accelerations
        self.q = np.zeros(4)
        self.v = np.zeros(4)
        self.tau = np.zeros(4)
        self.theta = np.zeros(2)
        self.theta_dot = np.zeros(2)
        self.joint_torque = np.zeros(2)
        self.elbow, self.tip = robot.elbow_frame, robot.tip_frame
        self.height = world.ground.height
        self.affine: tuple[float, ...] = (0.0,) * 8

    def flight_stage(self, y: list[float], tau: float) -> list[float]:
        q, v = self.q, self.v
        q[0], q[1], q[2], q[3], v[0], v[1], v[2], v[3] = y
        self.tau[3] = tau
        a0, a1, a2, a3 = pin.aba(self.model, self.data, q, v, self.tau).tolist()
        return [y[4], y[5], y[6], y[7], a0, a1, a2, a3]

    def flight_end(self, y: list[float], tau: float) -> tuple[list[float], float, float]:
        return self.flight_stage(y, tau), 0.0, 0.0

    def stance_stage(self, y: list[float], tau: float) -> list[float]:
        theta, theta_dot = self.theta, self.theta_dot
        theta[0], theta[1], theta_dot[0], theta_dot[1] = y
        self.joint_torque[1] = tau
        dd1, dd2 = self.accelerations(theta, theta_dot, self.joint_torque).tolist()
        return [y[2], y[3], dd1, dd2]

    def stance_end(
        self, y: list[float], tau: float, foot: tuple[float, float]
    ) -> tuple[list[float], float, float]:
        q, v = self.q, self.v
        q[0], q[1] = foot
        q[2], q[3], v[2], v[3] = y
        v[0] = v[1] = 0.0
        self.affine = self.pinned.affine(q, v)
        return self.stance_retorque(y, tau)

    def stance_retorque(self, y: list[float], tau: float) -> tuple[list[float], float, float]:
        """``stance_end`` at the state of the last ``stance_end`` call under another torque
        (eq. (6) is affine in tau: no Pinocchio pass)."""
        a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = self.affine
        return (
            [y[2], y[3], a0_1 + b_1 * tau, a0_2 + b_2 * tau],
            l0_x + l1_x * tau,
            l0_z + l1_z * tau,
        )

    def gaps(self, q: list[float]) -> tuple[float, float]:
        """Heights of the elbow and the tip above the ground under each [m]."""
        qa = self.q
        qa[0], qa[1], qa[2], qa[3] = q
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, qa)
        ex, _, ez = pin.updateFramePlacement(model, data, self.elbow).translation.tolist()
        tx, _, tz = pin.updateFramePlacement(model, data, self.tip).translation.tolist()
        return ez - self.height(ex), tz - self.height(tx)


# Dormand-Prince 5(4) coefficients (fixed step: the order-5 weights, no error estimate)
_A21 = 1 / 5
_A31, _A32 = 3 / 40, 9 / 40
_A41, _A42, _A43 = 44 / 45, -56 / 15, 32 / 9
_A51, _A52, _A53, _A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
_A61, _A62, _A63, _A64, _A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
_B1, _B3, _B4, _B5, _B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84


def _dp5(
    f: Callable[[list[float], float], list[float]],
    y: list[float],
    k1: list[float],
    h: float,
    tau: float,
) -> list[float]:
    """One Dormand-Prince order-5 step of length h [s] from y, with first stage k1 = f(y).

    Its seventh stage is f at the result (first same as last): the caller evaluates it there
    for the events, the log and the next step's k1.
    """
    z = zip
    k2 = f([a + h * _A21 * b1 for a, b1 in z(y, k1)], tau)
    k3 = f([a + h * (_A31 * b1 + _A32 * b2) for a, b1, b2 in z(y, k1, k2)], tau)
    k4 = f([a + h * (_A41 * b1 + _A42 * b2 + _A43 * b3) for a, b1, b2, b3 in z(y, k1, k2, k3)], tau)
    k5 = f(
        [
            a + h * (_A51 * b1 + _A52 * b2 + _A53 * b3 + _A54 * b4)
            for a, b1, b2, b3, b4 in z(y, k1, k2, k3, k4)
        ],
        tau,
    )
    k6 = f(
        [
            a + h * (_A61 * b1 + _A62 * b2 + _A63 * b3 + _A64 * b4 + _A65 * b5)
            for a, b1, b2, b3, b4, b5 in z(y, k1, k2, k3, k4, k5)
        ],
        tau,
    )
    return [
        a + h * (_B1 * b1 + _B3 * b3 + _B4 * b4 + _B5 * b5 + _B6 * b6)
        for a, b1, b3, b4, b5, b6 in z(y, k1, k3, k4, k5, k6)
    ]


class _Phase:
    """One phase: its state, derivative and event functions, with the hysteresis of its start.

    Args:
        plant: the kernels.
        phase: "stance" or "flight".
        mu: the world's friction coefficient.
        on_surface: the phase starts on its own event surface (after a lift-off or touchdown).
        y_full: the state (q, v) at the phase start (8 floats).
    """

    def __init__(
        self, plant: _Plant, phase: str, mu: float, on_surface: bool, y_full: list[float]
    ) -> None:
        self.phase = phase
        self.plant = plant
        self.mu = mu
        self.foot = (y_full[0], y_full[1])
        self._gaps_of: list[float] | None = None
        self._gaps = (0.0, 0.0)
        if phase == "stance":
            self.stage = plant.stance_stage
            self.end = lambda y, tau: plant.stance_end(y, tau, self.foot)
            self.retorque = plant.stance_retorque
            self.kinds = ["fall:elbow", "fall:tip", "liftoff"]
            self.shift = HYSTERESIS_LAM if on_surface else 0.0
            if math.isfinite(mu):
                self.kinds += ["slip", "slip"]
        else:
            self.stage = plant.flight_stage
            self.end = self.retorque = plant.flight_end
            self.kinds = ["fall:elbow", "fall:tip", "touchdown"]
            self.shift = HYSTERESIS_Z if on_surface else 0.0

    def state(self, y_full: list[float]) -> list[float]:
        """The phase's state from (q, v)."""
        return [y_full[2], y_full[3], y_full[6], y_full[7]] if self.phase == "stance" else y_full

    def full(self, y: list[float]) -> list[float]:
        """(q, v) from the phase's state."""
        if self.phase == "stance":
            return [self.foot[0], self.foot[1], y[0], y[1], 0.0, 0.0, y[2], y[3]]
        return y

    def full_derivative(self, d: list[float]) -> list[float]:
        """d(q, v)/dt from the phase's state derivative."""
        if self.phase == "stance":
            return [0.0, 0.0, d[0], d[1], 0.0, 0.0, d[2], d[3]]
        return d

    def events(self, y: list[float], lam_x: float, lam_z: float) -> list[float]:
        """Event function values at y (each crosses from >= 0 to < 0 at its event); the
        kinematics of the last y is kept (a tick asks again at the same state)."""
        plant = self.plant
        if y is not self._gaps_of:
            q = y[:4] if self.phase == "flight" else [*self.foot, y[0], y[1]]
            self._gaps, self._gaps_of = plant.gaps(q), y
        elbow, tip = self._gaps
        if self.phase == "flight":
            return [elbow, tip, y[1] - plant.height(y[0]) + self.shift]
        values = [elbow, tip, lam_z + self.shift]
        if len(self.kinds) == 5:
            values += [self.mu * lam_z - lam_x, self.mu * lam_z + lam_x]
        return values

    def at(self, y: list[float], k1: list[float], s: float, tau: float) -> list[float]:
        """Event function values after a step of length s [s] from y."""
        y1 = _dp5(self.stage, y, k1, s, tau)
        _, lam_x, lam_z = self.end(y1, tau)
        return self.events(y1, lam_x, lam_z)


class _Log:
    """Samples as Python lists (appended per step, converted once at the end)."""

    def __init__(self) -> None:
        self.t: list[float] = []
        self.y: list[list[float]] = []
        self.d_end: list[list[float]] = []
        self.d_start: list[list[float]] = []
        self.tau: list[float] = []
        self.saturated: list[bool] = []
        self.lam: list[tuple[float, float]] = []
        self.phase: list[str] = []

    def add(
        self, t: float, y: list[float], d: list[float], tau: float, sat: bool, lam, phase: str
    ) -> None:
        self.t.append(t)
        self.y.append(y)
        self.d_end.append(d)
        self.d_start.append(d)
        self.tau.append(tau)
        self.saturated.append(sat)
        self.lam.append(lam)
        self.phase.append(phase)

    def retorque(self, d: list[float], tau: float, sat: bool, lam) -> None:
        """The last sample is a tick: it carries the new torque, acceleration and force."""
        self.d_start[-1] = d
        self.tau[-1] = tau
        self.saturated[-1] = sat
        self.lam[-1] = lam

    def segment(self, phase: str, start: int) -> Segment:
        ts = np.array(self.t[start:])
        ys = np.array(self.y[start:])
        if ts.size < 2:
            return Segment(phase, float(ts[0]), float(ts[0]), constant_dense(ys[0]))
        dense = hermite_dense(ts, ys, np.array(self.d_start[start:]), np.array(self.d_end[start:]))
        return Segment(phase, float(ts[0]), float(ts[-1]), dense)

    def samples(self) -> dict[str, np.ndarray]:
        y = np.array(self.y)
        return {
            "t": np.array(self.t),
            "q": y[:, :4].copy(),
            "v": y[:, 4:].copy(),
            "a": np.array(self.d_start)[:, 4:].copy(),
            "tau": np.array(self.tau),
            "tau_saturated": np.array(self.saturated, dtype=bool),
            "lam": np.array(self.lam, dtype=float),
            "phase": np.array(self.phase, dtype=str),
        }


def simulate_sampled(
    robot: Acrobot,
    controller: Controller,
    world: World,
    q: np.ndarray,
    v: np.ndarray,
    t0: float,
    t_end: float,
    phase: str,
    rate: float,
    substeps: int,
    hold: float | None,
    max_events: int,
    progress: Callable[[str], None] | None,
    stop_after: Sequence[str],
    pushes: list[Push],
) -> Trajectory:
    """The sampled-data run of :func:`pinhop.simulate.simulate` (inputs checked there)."""
    plant = _Plant(robot, world)
    limit = robot.torque_limit
    on_event = getattr(controller, "on_event", None)
    dt = 1.0 / rate
    k = math.ceil(t0 * rate - 1e-9)  # the first tick at or after t0
    tick_now = abs(k * dt - t0) <= _TICK_TOL or hold is None
    if abs(k * dt - t0) <= _TICK_TOL:
        k += 1
    y_full = q.tolist() + v.tolist()
    if hold is not None:
        tau, saturated = min(max(hold, -limit), limit), abs(hold) > limit
    t = float(t0)
    log, segments = _Log(), []
    events: list[Event] = []
    on_surface = False
    while True:  # one phase per pass
        ph = _Phase(plant, phase, world.mu, on_surface, y_full)
        stage, end, full = ph.stage, ph.end, ph.full
        y = ph.state(y_full)
        start = len(log.t)
        if tick_now:
            tau, saturated = checked_torque(
                controller, limit, t, np.array(y_full[:4]), np.array(y_full[4:]), phase
            )
        d, lam_x, lam_z = end(y, tau)
        log.add(t, y_full, ph.full_derivative(d), tau, saturated, (lam_x, lam_z), phase)
        kind = stance_start(lam_x, lam_z, world.mu, on_surface) if phase == "stance" else None
        g = ph.events(y, lam_x, lam_z)
        t_push = pushes[0].t if pushes else math.inf
        if kind is None and t_push <= t:
            kind = "push"
        while kind is None and t < t_end:
            t_next = min(k * dt, t_end, t_push)
            n = max(1, math.ceil((t_next - t) / dt * substeps - 1e-9))
            for j in range(n):
                t_step = t_next if j == n - 1 else t + (t_next - t) / (n - j)
                h = t_step - t
                y1 = _dp5(stage, y, d, h, tau)
                d1, lam_x, lam_z = end(y1, tau)
                g1 = ph.events(y1, lam_x, lam_z)
                crossed = (
                    [i for i, (a, b) in enumerate(zip(g, g1, strict=True)) if b < 0 <= a]
                    if min(g1) < 0
                    else None
                )
                if crossed:
                    s, i_hit = _locate(ph, y, d, h, tau, crossed, g)
                    if s < h:
                        y1 = _dp5(stage, y, d, s, tau) if s > 0 else y
                        d1, lam_x, lam_z = end(y1, tau)
                        t_step = t + s
                    kind = ph.kinds[i_hit]
                t = t_step
                y, d, g = y1, d1, g1
                log.add(t, full(y), ph.full_derivative(d), tau, saturated, (lam_x, lam_z), phase)
                if kind is not None:
                    break
            if kind is None and t == t_push:
                kind = "push"
            if kind is None and t >= k * dt - _TICK_TOL and t < t_end:  # a tick: new torque
                k += 1
                y_full = full(y)
                if not math.isfinite(sum(y_full)):
                    raise SimulationError(
                        f"state became non-finite at t={t}: q={y_full[:4]}, v={y_full[4:]}"
                    )
                tau, saturated = checked_torque(
                    controller, limit, t, np.array(y_full[:4]), np.array(y_full[4:]), phase
                )
                d, lam_x, lam_z = ph.retorque(y, tau)  # y: the last end() state
                log.retorque(ph.full_derivative(d), tau, saturated, (lam_x, lam_z))
                if phase == "stance":
                    kind = stance_start(lam_x, lam_z, world.mu, on_surface)
                g = ph.events(y, lam_x, lam_z)
        segments.append(log.segment(phase, start))
        y_full = full(y)
        if kind is None:  # ran to t_end
            break
        qe, ve = np.array(y_full[:4]), np.array(y_full[4:])
        if kind == "push":
            event, next_phase = handle_push(robot, world, phase, pushes.pop(0), qe, ve)
        else:

            def flight_torque(held: tuple[float, bool] = (tau, saturated)) -> tuple[float, bool]:
                return held  # the tick's torque, held on after a lift-off

            event, next_phase = handle_event(
                robot, world, kind, phase, t, qe, ve, np.array([lam_x, lam_z]), flight_torque
            )  # fmt: skip
        record_event(events, event, phase, next_phase, max_events, progress, on_event)
        if next_phase is None:
            break
        if kind in ("push", "touchdown"):
            y_full = y_full[:4] + event.info["v_plus"].tolist()
        if next_phase == "stance":
            y_full[1] = world.ground.height(y_full[0])
        on_surface = on_surface if next_phase == phase else True
        phase = next_phase
        tick_now = t >= k * dt - _TICK_TOL and t < t_end
        if tick_now:
            k += 1
        if t >= t_end or event.kind in stop_after:
            break
    traj = Trajectory(log.samples(), events, segments)
    traj.final = (phase, np.array(y_full[:4]), np.array(y_full[4:]))
    return traj


def _locate(
    ph: _Phase,
    y: list[float],
    d: list[float],
    h: float,
    tau: float,
    crossed: list[int],
    g0: list[float],
) -> tuple[float, int]:
    """(s, i): the earliest event i among ``crossed`` at step length s in [0, h] [s]."""
    best = (h, crossed[0])
    for i in crossed:
        if g0[i] == 0.0:
            return 0.0, i
        s = brentq(lambda s, i=i: ph.at(y, d, s, tau)[i], 0.0, h, xtol=_XTOL, rtol=1e-15)
        best = min(best, (s, i))
    return best
