"""The sampled simulator's log and its two routes of the steps between ticks: the compiled kernel's
and Pinocchio's (the reference), on the same log rows, and a phase's event surfaces on a row
(:mod:`pinhop.sim.sampled`).
"""

from __future__ import annotations

import bisect
import ctypes
import math
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from pinhop.compiled.check import load_kernel
from pinhop.compiled.expressions import ADVANCE_ARGS, DP5_A, DP5_B, LOG_COLUMNS, WIDTH
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import SimulationError, StateError
from pinhop.robot.model import Acrobot
from pinhop.sim.trajectory import Segment, constant_dense, hermite_dense

__all__ = ["ROUTES", "PinocchioRoute", "SampledLog"]

ROUTES = ("auto", "kernel", "pinocchio")
"""How a step is computed: the compiled kernel where it loads, else Pinocchio ("auto"); the
kernel or an error; Pinocchio (the reference)."""
_ROW_BYTES = 8 * WIDTH
_D, _LAM, _ACC0, _ACC1 = (LOG_COLUMNS[c] for c in ("D", "LAM", "ACC0", "ACC1"))
_LAM0, _LAM1, _POINTS = LOG_COLUMNS["LAM0"], LOG_COLUMNS["LAM1"], LOG_COLUMNS["POINTS"]
_DS, _LAMS, _TAU, _H, _T, _G = (LOG_COLUMNS[c] for c in ("DS", "LAMS", "TAU", "H", "T", "G"))

Step = Callable[[int, int, float, float], object]
"""A step entry: (start address, row address, tau [N m], h [s]) (:mod:`pinhop.compiled`)."""
Advance = Callable[[int, int, int, int, float, float, int], int]
"""The steps to the next tick: (flight, p, rows address, n, t, t_next, steps) -> steps taken
(:mod:`pinhop.compiled`'s ``advance``)."""


class SampledLog:
    """The sampled simulator's log: the run's rows (:data:`pinhop.compiled.LOG_COLUMNS`) in
    one float64 array that grows by doubling; row 0 is scratch (a phase's start state), the
    samples are rows 1 .. n."""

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


class PinocchioRoute:
    """The step entries on Pinocchio (the reference route, ``route="pinocchio"``), on the rows
    of a :class:`SampledLog` (set :attr:`log` before stepping): the compiled kernel's
    ``stance_step``, ``flight_step``, ``surfaces``, ``tick`` and ``advance`` in Python, with
    the same addresses and rows (:mod:`pinhop.compiled`), e.g. to hold a kernel to it."""

    def __init__(self, robot: Acrobot) -> None:
        self.model = robot.model
        self.data = robot.model.createData()
        self.pinned = PinnedStance(robot, compiled=False)
        self.accelerations = self.pinned.accelerations
        self.q, self.v, self.tau = np.zeros(4), np.zeros(4), np.zeros(4)
        self.theta, self.theta_dot, self.joint_torque = np.zeros(2), np.zeros(2), np.zeros(2)
        self.elbow, self.tip = robot.elbow_frame, robot.tip_frame
        self.log: SampledLog | None = None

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

    def __init__(self, robot: Acrobot, route: str, log: SampledLog) -> None:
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
            reference = PinocchioRoute(robot)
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
