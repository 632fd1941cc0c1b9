"""Sampled-data simulation: the controller at a fixed rate, its torque held between ticks.

The controller is called once per tick, at t_k = k / rate (k integer, the grid anchored at
t = 0), and its torque is held until the next tick (zero-order hold), across any event. Between
ticks a fixed-step explicit Runge-Kutta method integrates the plant's dynamics in ``substeps``
equal steps per tick, aligned with the ticks: the stance as the pinned robot (eq. (6)), the
flight as the free robot. The method is Dormand-Prince's order-5 formula at a fixed step (no
error estimate; :data:`pinhop.compiled.DP5_A`), chosen on measurement: at 1 kHz with one step per
tick, on a stance swung by a 60 N m push-off (theta2ddot up to 230 rad/s^2), classical RK4 stays
within 8e-9 of DOP853 at rtol 1e-13 over 40 ms and grows past 1e-8, while this method stays
within 2e-12 (tests/test_sampled.py holds it to 1e-8 and 1e-9 s over whole
stance-flight-stance runs).

Two routes compute the steps, with the same results to rounding (tests/test_kernel.py: 1e-10
in the state, 1e-9 s in the event times): the robot's compiled kernel (:mod:`pinhop.compiled`),
used wherever it loads, where one C call takes the steps from a tick to the next with their
event tests and one more sets a tick's torque; and Pinocchio's (the reference, and the route
where no C compiler is found), the same entries in Python: the stance's inner stages by ABA on
the fixed-base arm (:meth:`pinhop.contact.pinned.PinnedStance.accelerations`), its step end
with lam by the crba/nle route (:meth:`pinhop.contact.pinned.PinnedStance.affine`), the flight
by the free robot's ABA. Each step writes one row of the run's log
(:data:`pinhop.compiled.COLUMNS`): the end state, its derivative and lam under the held torque,
their affine maps of the torque, the elbow and the tip, the event functions; at a tick the row's
start derivative, lam and torque are rewritten for the new torque from those maps (eq. (6) is affine
in tau: no dynamics pass).

Events inside a step (touchdown, slip, fall, lift-off by lam_z reaching 0) are found by a sign
change of their functions between the step's ends and located by Brent's method on the step
length of the step map from the step's start (to 1e-13 s); the event is applied to that
integrated state, and the rest of the tick runs from it with the same held torque. A sign
change that comes and goes within one step is not seen (as with any step-end test). At a tick
in stance the new torque may need lam_z < 0 (a lift-off at that tick, checked for consistency
with the new torque in flight) or leave the friction cone (a slip at that tick). A step that
ends in a state that is not finite ends the run with a SimulationError.

The log has a sample at every step end (a tick sample carries the new torque, its acceleration
and force); the dense output is the cubic Hermite of each step from its end states and the
derivatives under that step's torque.
"""

from __future__ import annotations

import bisect
import ctypes
import math
from collections.abc import Callable, Sequence

import numpy as np
import pinocchio as pin
from scipy.optimize import brentq

from pinhop.compiled.check import load_kernel
from pinhop.compiled.expressions import ADVANCE_ARGS, COLUMNS, DP5_A, DP5_B, WIDTH
from pinhop.compiled.source import surface_parameters
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import SimulationError, StateError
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
from pinhop.push import Push
from pinhop.robot.model import Acrobot
from pinhop.trajectory import Event, Segment, Trajectory, constant_dense, hermite_dense
from pinhop.world import World

__all__ = ["ROUTES", "simulate_sampled"]

ROUTES = ("auto", "kernel", "pinocchio")
"""How a step is computed: the compiled kernel where it loads, else Pinocchio ("auto"); the
kernel or an error; Pinocchio (the reference)."""

_TICK_TOL = 1e-12  # [s] an event this close before a tick is taken as at the tick
_XTOL = 1e-13  # [s] event location tolerance of Brent's method
_ROW_BYTES = 8 * WIDTH
_D, _LAM, _ACC0, _ACC1 = COLUMNS["D"], COLUMNS["LAM"], COLUMNS["ACC0"], COLUMNS["ACC1"]
_LAM0, _LAM1, _POINTS = COLUMNS["LAM0"], COLUMNS["LAM1"], COLUMNS["POINTS"]
_DS, _LAMS, _TAU, _H, _T, _G = (COLUMNS[c] for c in ("DS", "LAMS", "TAU", "H", "T", "G"))

Step = Callable[[int, int, float, float], object]
"""A step entry: (start address, row address, tau [N m], h [s]) (:mod:`pinhop.compiled`)."""
Advance = Callable[[int, int, int, int, float, float, int], int]
"""The steps to the next tick: (flight, p, rows address, n, t, t_next, steps) -> steps taken
(:mod:`pinhop.compiled`'s ``advance``)."""


class _Log:
    """The run's log rows (:data:`pinhop.compiled.COLUMNS`) in one float64 array that grows by
    doubling; row 0 is scratch (a phase's start state), the samples are rows 1 .. n."""

    def __init__(self, capacity: int) -> None:
        self.rows = np.zeros((max(capacity, 16), WIDTH))
        self.n = 0
        self._bind()
        self.ticks: list[tuple[int, bool]] = []  # (row, saturated) where the torque was set
        self.phases: list[tuple[int, str]] = []  # (first row, phase) of each segment

    def _bind(self) -> None:
        self.base = self.rows.ctypes.data
        self.flat = self.rows.reshape(-1).data

    def grow(self) -> None:
        """Double the capacity (the base address and ``flat`` change)."""
        rows = np.zeros((2 * self.rows.shape[0], WIDTH))
        rows[: self.rows.shape[0]] = self.rows
        self.rows = rows
        self._bind()

    def segment(self, phase: str, start: int) -> Segment:
        rows = self.rows[start : self.n + 1]
        ts, ys = rows[:, _T], rows[:, :8]
        if ts.size < 2:
            return Segment(phase, float(ts[0]), float(ts[0]), constant_dense(ys[0].copy()))
        dense = hermite_dense(ts.copy(), ys.copy(), rows[:, _DS : _DS + 8].copy(),
                              rows[:, _D : _D + 8].copy())  # fmt: skip
        return Segment(phase, float(ts[0]), float(ts[-1]), dense)

    def samples(self) -> dict[str, np.ndarray]:
        rows = self.rows[1 : self.n + 1]
        index = np.arange(1, self.n + 1)
        tick_rows = np.array([r for r, _ in self.ticks])
        tick_sat = np.array([s for _, s in self.ticks], dtype=bool)
        starts = np.array([r for r, _ in self.phases])
        labels = np.array([p for _, p in self.phases], dtype=str)
        return {
            "t": rows[:, _T].copy(),
            "q": rows[:, 0:4].copy(),
            "v": rows[:, 4:8].copy(),
            "a": rows[:, _DS + 4 : _DS + 8].copy(),
            "tau": rows[:, _TAU].copy(),
            "tau_saturated": tick_sat[np.searchsorted(tick_rows, index, side="right") - 1],
            "lam": rows[:, _LAMS : _LAMS + 2].copy(),
            "phase": labels[np.searchsorted(starts, index, side="right") - 1],
        }


class _PinocchioRoute:
    """The step entries on Pinocchio (the reference route), on the rows of a :class:`_Log`."""

    def __init__(self, robot: Acrobot) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.pinned = PinnedStance(robot, compiled=False)
        self.accelerations = self.pinned.accelerations
        self.q, self.v, self.tau = np.zeros(4), np.zeros(4), np.zeros(4)
        self.theta, self.theta_dot, self.joint_torque = np.zeros(2), np.zeros(2), np.zeros(2)
        self.elbow, self.tip = robot.elbow_frame, robot.tip_frame
        self.log: _Log | None = None

    def _rows(self, start: int, row: int) -> tuple[list[float], np.ndarray]:
        """The start row's values and the row to write (addresses into the bound log)."""
        assert self.log is not None
        rows, base = self.log.rows, self.log.base
        return rows[(start - base) // _ROW_BYTES].tolist(), rows[(row - base) // _ROW_BYTES]

    def _flight_rhs(self, y: list[float], tau: float) -> list[float]:
        q, v = self.q, self.v
        q[0], q[1], q[2], q[3], v[0], v[1], v[2], v[3] = y
        self.tau[3] = tau
        a0, a1, a2, a3 = pin.aba(self.model, self.data, q, v, self.tau).tolist()
        return [y[4], y[5], y[6], y[7], a0, a1, a2, a3]

    def _stance_rhs(self, y: list[float], tau: float) -> list[float]:
        theta, theta_dot = self.theta, self.theta_dot
        theta[0], theta[1], theta_dot[0], theta_dot[1] = y
        self.joint_torque[1] = tau
        dd1, dd2 = self.accelerations(theta, theta_dot, self.joint_torque).tolist()
        return [y[2], y[3], dd1, dd2]

    def _points(self, q: list[float]) -> list[float]:
        """Elbow (x, z) and tip (x, z) [m]."""
        qa = self.q
        qa[0], qa[1], qa[2], qa[3] = q
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, qa)
        ex, _, ez = pin.updateFramePlacement(model, data, self.elbow).translation.tolist()
        tx, _, tz = pin.updateFramePlacement(model, data, self.tip).translation.tolist()
        return [ex, ez, tx, tz]

    def stance_step(self, start: int, row: int, tau: float, h: float) -> int:
        src, dst = self._rows(start, row)
        x, z = src[0], src[1]
        y = [src[2], src[3], src[6], src[7]]
        if h > 0.0:  # the first stage: the start row's derivative if under this torque
            d = src[_DS : _DS + 8]
            k1 = [d[2], d[3], d[6], d[7]] if src[_TAU] == tau else self._stance_rhs(y, tau)
            y = _dp5(self._stance_rhs, y, k1, h, tau)
        q, v = self.q, self.v
        q[:] = (x, z, y[0], y[1])
        v[:] = (0.0, 0.0, y[2], y[3])
        a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = self.pinned.affine(q, v)
        rate = [0.0, 0.0, y[2], y[3], 0.0, 0.0, a0_1 + b_1 * tau, a0_2 + b_2 * tau]
        lam = [l0_x + l1_x * tau, l0_z + l1_z * tau]
        dst[: _H + 1] = [
            x, z, y[0], y[1], 0.0, 0.0, y[2], y[3], *rate, *lam,
            0.0, 0.0, a0_1, a0_2, 0.0, 0.0, b_1, b_2, l0_x, l0_z, l1_x, l1_z,
            *self._points([x, z, y[0], y[1]]), *rate, *lam, tau, h,
        ]  # fmt: skip
        return 0

    def flight_step(self, start: int, row: int, tau: float, h: float) -> int:
        src, dst = self._rows(start, row)
        y = src[:8]
        if h > 0.0:
            k1 = src[_DS : _DS + 8] if src[_TAU] == tau else self._flight_rhs(y, tau)
            y = _dp5(self._flight_rhs, y, k1, h, tau)
        rate = self._flight_rhs(y, tau)
        pin.computeMinverse(self.model, self.data, self.q)
        unit = self.data.Minv[:, 3].tolist()  # the last column: in the upper triangle filled
        acc0 = [a - b * tau for a, b in zip(rate[4:], unit, strict=True)]
        dst[: _H + 1] = [
            *y, *rate, 0.0, 0.0, *acc0, *unit, 0.0, 0.0, 0.0, 0.0, *self._points(y[:4]),
            *rate, 0.0, 0.0, tau, h,
        ]  # fmt: skip
        return 0

    def bind_phase(self, parameters: list[float]) -> int:
        """The phase's event functions (:func:`pinhop.compiled.surface_parameters`)."""
        self.surfaces_of = _Surfaces(parameters)
        return 0

    def surfaces(self, p: int, row: int) -> int:
        assert self.log is not None
        return self.surfaces_of.write(self.log.rows[(row - self.log.base) // _ROW_BYTES])

    def tick(self, p: int, row: int, tau: float) -> int:
        assert self.log is not None
        r = self.log.rows[(row - self.log.base) // _ROW_BYTES]
        r[_DS : _DS + 4] = r[_D : _D + 4]
        r[_DS + 4 : _DS + 8] = r[_ACC0 : _ACC0 + 4] + r[_ACC1 : _ACC1 + 4] * tau
        r[_LAMS : _LAMS + 2] = r[_LAM0 : _LAM0 + 2] + r[_LAM1 : _LAM1 + 2] * tau
        r[_TAU] = tau
        return self.surfaces_of.write(r)

    def advance(
        self, flight: int, p: int, base: int, n: int, t: float, t_next: float, steps: int
    ) -> int:
        """The kernel's ``advance`` (:mod:`pinhop.compiled`) on this route."""
        assert self.log is not None
        step, rows = self.flight_step if flight else self.stance_step, self.log.rows
        for j in range(steps):
            t_step = t_next if j == steps - 1 else t + (t_next - t) / (steps - j)
            step(base + n * _ROW_BYTES, base + (n + 1) * _ROW_BYTES, rows[n, _TAU], t_step - t)
            rows[n + 1, _T] = t_step
            if not math.isfinite(sum(rows[n + 1, :8].tolist())):
                return -(j + 1)
            m = self.surfaces_of.write(rows[n + 1])
            g0, g1 = rows[n, _G : _G + m].tolist(), rows[n + 1, _G : _G + m].tolist()
            if min(g1) < 0 and any(b < 0 <= a for a, b in zip(g0, g1, strict=True)):
                return j
            t = t_step
            n += 1
        return steps


_ROW2, _ROW3, _ROW4, _ROW5, _ROW6 = DP5_A[1:]
_A21 = _ROW2[0]
_A31, _A32 = _ROW3
_A41, _A42, _A43 = _ROW4
_A51, _A52, _A53, _A54 = _ROW5
_A61, _A62, _A63, _A64, _A65 = _ROW6
_B1, _, _B3, _B4, _B5, _B6 = DP5_B


def _dp5(
    f: Callable[[list[float], float], list[float]],
    y: list[float],
    k1: list[float],
    h: float,
    tau: float,
) -> list[float]:
    """One Dormand-Prince order-5 step of length h [s] from y, with first stage k1 = f(y)."""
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


class _Route:
    """The step entries of a run: the compiled kernel's or Pinocchio's."""

    def __init__(self, robot: Acrobot, route: str, log: _Log) -> None:
        if route not in ROUTES:
            raise StateError(f"route={route!r}, expected one of {ROUTES}")
        kernel = None if route == "pinocchio" else load_kernel(robot)
        if kernel is None and route == "kernel":
            raise SimulationError(
                "route='kernel' but the robot has no compiled kernel (no C compiler found, "
                "the build failed, or its closed form disagrees with Pinocchio); "
                "route='auto' runs Pinocchio's"
            )
        self.compiled = kernel is not None
        self._parameters: ctypes.Array[ctypes.c_double] | None = None
        if kernel is not None:
            self.stance_step: Step = kernel.stance_step
            self.flight_step: Step = kernel.flight_step
            self.surfaces: Callable[[int, int], int] = kernel.surfaces
            self.tick: Callable[[int, int, float], int] = kernel.tick
            self.advance: Advance = _packed(kernel.advance_packed)
        else:
            reference = _PinocchioRoute(robot)
            reference.log = log
            self.reference = reference
            self.stance_step = reference.stance_step
            self.flight_step = reference.flight_step
            self.surfaces = reference.surfaces
            self.tick = reference.tick
            self.advance = reference.advance

    def bind_phase(self, parameters: list[float]) -> int:
        """The address ``p`` of the phase's event-function parameters for the entries."""
        if not self.compiled:
            return self.reference.bind_phase(parameters)
        self._parameters = (ctypes.c_double * len(parameters))(*parameters)
        return ctypes.addressof(self._parameters)


def _packed(entry: Callable[[int], int]) -> Advance:
    """The kernel's ``advance`` called on one record of its arguments
    (:data:`pinhop.compiled.ADVANCE_ARGS`, written in place at each call)."""
    record = (ctypes.c_double * (ADVANCE_ARGS.size // 8))()
    address, pack = ctypes.addressof(record), ADVANCE_ARGS.pack_into

    def advance(flight: int, p: int, base: int, n: int, t: float, t_next: float, steps: int) -> int:
        pack(record, 0, flight, n, steps, p, base, t, t_next)
        return entry(address)

    return advance


class _Surfaces:
    """A phase's event functions on a log row (each crosses from >= 0 to < 0 at its event),
    from :func:`pinhop.compiled.surface_parameters`: the elbow's and the tip's height above the
    ground under each, then in flight the foot's, in stance lam_z and, with a finite mu, the
    cone's two sides; the hysteresis shift of a phase that starts on its own surface; lam is
    the row's ``LAMS`` (under the torque acting after the row). The kernel's ``surfaces``
    entry is the same in C."""

    def __init__(self, parameters: list[float]) -> None:
        kind, self.mu, self.shift, count = parameters[:4]
        self.kind = int(kind)
        self.edges = parameters[4 : 4 + int(count)]
        self.heights = parameters[4 + int(count) :]

    def height(self, x: float) -> float:
        return self.heights[bisect.bisect_right(self.edges, x)]

    def write(self, row: np.ndarray) -> int:
        """The values into the row's ``G`` columns; returns how many."""
        r = row.tolist()
        height = self.height
        p = _POINTS
        values = [r[p + 1] - height(r[p]), r[p + 3] - height(r[p + 2])]
        if self.kind == 2:
            values.append(r[1] - height(r[0]) + self.shift)
        else:
            lam_x, lam_z = r[_LAMS], r[_LAMS + 1]
            values.append(lam_z + self.shift)
            if self.kind == 1:
                values += [self.mu * lam_z - lam_x, self.mu * lam_z + lam_x]
        row[_G : _G + len(values)] = values
        return len(values)


def _kinds(phase: str, world: World, on_surface: bool) -> tuple[list[str], list[float]]:
    """The events of a phase's surfaces, in the order of their functions, and the functions'
    parameters (:func:`pinhop.compiled.surface_parameters`)."""
    if phase == "flight":
        shift = HYSTERESIS_Z if on_surface else 0.0
        kinds, code = ["fall:elbow", "fall:tip", "touchdown"], 2
    else:
        shift = HYSTERESIS_LAM if on_surface else 0.0
        kinds, code = ["fall:elbow", "fall:tip", "liftoff"], 0
        if math.isfinite(world.mu):
            kinds, code = [*kinds, "slip", "slip"], 1
    return kinds, surface_parameters(code, world.mu, shift, world.ground)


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
    route: str = "auto",
) -> Trajectory:
    """The sampled-data run of :func:`pinhop.simulate.simulate` (inputs checked there);
    ``route``: one of :data:`ROUTES`."""
    log = _Log(math.ceil((t_end - t0) * rate * substeps) + 8)
    plant = _Route(robot, route, log)
    limit, mu = robot.torque_limit, world.mu
    on_event = getattr(controller, "on_event", None)
    dt = 1.0 / rate
    k = math.ceil(t0 * rate - 1e-9)  # the first tick at or after t0
    tick_now = abs(k * dt - t0) <= _TICK_TOL or hold is None
    if abs(k * dt - t0) <= _TICK_TOL:
        k += 1
    y_full = q.tolist() + v.tolist()
    tau, saturated = 0.0, False
    if hold is not None:
        tau, saturated = min(max(hold, -limit), limit), abs(hold) > limit
    t = float(t0)
    segments: list[Segment] = []
    events: list[Event] = []
    on_surface = False
    while True:  # one phase per pass
        flight = phase == "flight"
        step = plant.flight_step if flight else plant.stance_step
        surfaces, tick, advance = plant.surfaces, plant.tick, plant.advance
        kinds, parameters = _kinds(phase, world, on_surface)
        p = plant.bind_phase(parameters)
        if not flight:
            y_full[4] = y_full[5] = 0.0
        log.rows[0, :8] = y_full
        if log.n + 2 >= log.rows.shape[0]:
            log.grow()
        n = start = log.n = log.n + 1
        log.phases.append((n, phase))
        if tick_now:
            tau, saturated = checked_torque(
                controller, limit, t, np.array(y_full[:4]), np.array(y_full[4:]), phase
            )
        log.ticks.append((n, saturated))
        base, flat, rows = log.base, log.flat, log.rows
        step(base, base + n * _ROW_BYTES, tau, 0.0)
        surfaces(p, base + n * _ROW_BYTES)
        rows[n, _T] = t
        o = n * WIDTH
        kind = (
            None if flight else stance_start(flat[o + _LAMS], flat[o + _LAMS + 1], mu, on_surface)
        )
        t_push = pushes[0].t if pushes else math.inf
        if kind is None and t_push <= t:
            kind = "push"
        while kind is None and t < t_end:  # the hot loop: comparisons, not min/max calls
            t_next = k * dt
            if t_end < t_next:
                t_next = t_end
            if t_push < t_next:
                t_next = t_push
            steps = math.ceil((t_next - t) / dt * substeps - 1e-9)
            if steps < 1:
                steps = 1
            while n + steps + 2 >= len(rows):
                log.grow()
                base, flat, rows = log.base, log.flat, log.rows
            done = advance(flight, p, base, n, t, t_next, steps)
            if done == steps:
                n += steps
                t = t_next
            elif done < 0:
                n -= done
                raise SimulationError(
                    f"state became non-finite at t={rows[n, _T]}: q={rows[n, :4]}, v={rows[n, 4:8]}"
                )
            else:  # step `done` crossed an event surface: locate the event in it
                n += done
                t, t_full = float(rows[n, _T]), float(rows[n + 1, _T])
                g0, g1 = rows[n, _G : _G + len(kinds)].tolist(), rows[n + 1, _G : _G + len(kinds)]
                crossed = [i for i, (a, b) in enumerate(zip(g0, g1, strict=True)) if b < 0 <= a]
                h = t_full - t
                start_row, row = base + n * _ROW_BYTES, base + (n + 1) * _ROW_BYTES
                s, i_hit = _locate(step, surfaces, p, flat, start_row, row, (n + 1) * WIDTH,
                                   h, tau, crossed, g0)  # fmt: skip
                step(start_row, row, tau, s)  # the event state
                surfaces(p, row)
                n += 1
                t = t + s if s < h else t_full
                rows[n, _T] = t
                kind = kinds[i_hit]
            log.n = n
            if kind is None and t == t_push:
                kind = "push"
            if kind is None and t >= k * dt - _TICK_TOL and t < t_end:  # a tick: new torque
                k += 1
                y = rows[n, :8].copy()  # the controller's own (q, v): one copy, two views
                tau, saturated = checked_torque(controller, limit, t, y[:4], y[4:], phase)
                tick(p, base + n * _ROW_BYTES, tau)
                log.ticks.append((n, saturated))
                if not flight:
                    o = n * WIDTH
                    kind = stance_start(flat[o + _LAMS], flat[o + _LAMS + 1], mu, on_surface)
        segments.append(log.segment(phase, start))
        y_full = log.rows[n, :8].tolist()
        lam = log.rows[n, _LAMS : _LAMS + 2].copy()
        if kind is None:  # ran to t_end
            break
        qe, ve = np.array(y_full[:4]), np.array(y_full[4:])
        if kind == "push":
            event, next_phase = handle_push(robot, world, phase, pushes.pop(0), qe, ve)
        else:

            def flight_torque(held: tuple[float, bool] = (tau, saturated)) -> tuple[float, bool]:
                return held  # the tick's torque, held on after a lift-off

            event, next_phase = handle_event(
                robot, world, kind, phase, t, qe, ve, lam, flight_torque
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
    step: Step,
    surfaces: Callable[[int, int], int],
    p: int,
    flat: memoryview,
    start: int,
    row: int,
    o: int,
    h: float,
    tau: float,
    crossed: list[int],
    g0: list[float],
) -> tuple[float, int]:
    """(s, i): the earliest event i among ``crossed`` at step length s in [0, h] [s], the
    step from the row at address ``start`` written to the row at ``row`` (offset ``o`` in
    ``flat``) for each trial length."""

    def at(s: float, i: int) -> float:
        step(start, row, tau, s)
        surfaces(p, row)
        return float(flat[o + _G + i])

    best = (h, crossed[0])
    for i in crossed:
        if g0[i] == 0.0:
            return 0.0, i
        s = brentq(at, 0.0, h, args=(i,), xtol=_XTOL, rtol=1e-15)
        best = min(best, (s, i))
    return best
