"""Identification of the acrobot's dynamics from its own motion: the plant is not the model.

Everything the controllers predict depends on the link masses, CoM offsets and inertias only
through five *base parameters* (the lengths l1, l2 and g are the model's, known):

- a = I1 + I2 + m1 c1^2 + m2 (l1^2 + c2^2) and d = I2 + m2 c2^2, the second moments about the
  foot and the elbow;
- e1 = m1 c1 + m2 l1 and e2 = m2 c2, the first moments about the foot and the elbow;
- m = m1 + m2, the total mass.

The pinned stance (eq. (6) with the foot fixed) is M_s = [[a + 2 l1 e2 cos th2, d + l1 e2 cos
th2], [., d]] with the potential g (e1 sin th1 + e2 sin th12): linear in (a, d, e1, e2), and
blind to m (a mass at the foot does not move). The contact force is lam = (e1 e(th1) + e2
e(th12))'' + m g z (Newton for the whole body), the flight's mass matrix about the CoM is M_s -
J^T J / m with J the Jacobian of e1 e(th1) + e2 e(th12) (König), the CoM is the foot plus that
sum over m, and the touchdown impulse conserves M_s th' + J^T v_foot: so m comes from the
flight, where the CoM follows its parabola (eq. (4)).

The fits are linear least squares on integrals, not on differentiated rates (sensor noise):

- stance: Lagrange's equations p' - dL/dth = (0, tau), p = M_s th' the generalised momentum,
  weighted by a hat w on [t0, t0 + W] (zero at both ends, 1 in the middle) and integrated by
  parts: -int w' p dt - int w dL/dth dt = int w (0, tau) dt, one window from every sample, the
  torque held between ticks as the controller applied it. The rates enter only through
  integrals over half-windows, so their noise averages out (a boxcar window's ends carry it
  whole, and least squares with noise in the regressor shrinks the fit: under the campaign's
  0.01 rad/s, 20 ms boxcars biased phase B's first 0.4 s by -23 to -37 %);
- flight: foot(t) = p0 + v0 t - g t^2 / 2 z - (e1 e(th1) + e2 e(th12)) / m, linear in (p0, v0,
  1 / m).

Any physical robot with the five values has the same dynamics; :meth:`BaseParameters.params`
picks the one with the model's c2 (``tests/robot/test_identify.py`` holds its stance, flight, lam
and impact to Pinocchio's for the identified robot's own).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from pinhop.errors import IdentificationError
from pinhop.robot.model import AcrobotParams
from pinhop.robot.planar import first_moments, stance_inertia

__all__ = ["BaseParameters", "MotionRecord", "flight_mass", "stance_base"]

WINDOW = 0.1
"""[s] support of the stance fit's hat windows (each gives two equations): long enough for the
rates' noise to average over its halves, three of them in phase B's first 0.4 s
(``tests/robot/test_identify.py`` measures the noise)."""
_GAP = 5e-3
"""[s] a stance record with a gap longer than this is two records."""
_CONDITION_MAX = 1e6
"""A fit whose scaled regressor is worse conditioned than this is not excited enough."""
RESIDUAL_MAX = 5e-3
"""A fit whose residual is more than this fraction of its right-hand side's norm is rejected.
Measured on the gait's phase B: pinhop's plant 2e-5 (its flight 2e-8), MuJoCo's soft contact
and 1 cm foot sphere 1.9e-3, a plant whose motor saturates at 5 N m (the record holding the
torque commanded) 9e-3, sensor noise (0.1 deg, 1 mm, 0.01 rad/s) 0.01-0.04: a noisy record is
rejected too (a miss; the model is kept)."""


@dataclass(frozen=True)
class BaseParameters:
    """The five combinations of the inertial parameters the dynamics depend on (module
    docstring): a, d [kg m^2], e1, e2 [kg m], m [kg]."""

    a: float
    d: float
    e1: float
    e2: float
    m: float

    @classmethod
    def of(cls, p: AcrobotParams) -> BaseParameters:
        """The base parameters of the physical parameters ``p``."""
        a, _, d = stance_inertia(p)
        e1, e2 = first_moments(p)
        return cls(a=a, d=d, e1=e1, e2=e2, m=p.m1 + p.m2)

    def difference(self, other: BaseParameters) -> float:
        """The largest relative difference of one parameter from ``other``'s."""
        mine, theirs = self.as_array(), other.as_array()
        return float(np.max(np.abs(mine - theirs) / np.abs(theirs)))

    def as_array(self) -> np.ndarray:
        return np.array([self.a, self.d, self.e1, self.e2, self.m])

    def params(self, template: AcrobotParams) -> AcrobotParams:
        """A physical robot with these base parameters: ``template``'s lengths, limits and
        c2, the rest solved from the definitions (module docstring).

        Raises:
            IdentificationError: no physical robot (a mass, CoM offset or inertia <= 0).
        """
        l1, c2 = template.l1, template.c2
        m2 = self.e2 / c2
        i2 = self.d - m2 * c2**2
        m1 = self.m - m2
        c1 = (self.e1 - m2 * l1) / m1 if m1 > 0 else math.nan
        i1 = self.a - i2 - m1 * c1**2 - m2 * (l1**2 + c2**2)
        solved = {"m1": m1, "m2": m2, "c1": c1, "I1": i1, "I2": i2}
        values = {k: float(v) for k, v in solved.items()}
        bad = {k: v for k, v in values.items() if not (math.isfinite(v) and v > 0)}
        if bad:
            raise IdentificationError(
                f"base parameters {self} give {bad}, expected a robot with every mass, CoM "
                "offset and inertia > 0"
            )
        return replace(template, **values)


def stance_base(
    t: np.ndarray,
    x: np.ndarray,
    tau: np.ndarray,
    l1: float,
    g: float,
    window: float = WINDOW,
) -> np.ndarray:
    """(a, d, e1, e2) from pinned-stance samples (module docstring).

    Args:
        t: tick times (N,) [s], increasing.
        x: (theta1, theta2, theta1dot, theta2dot) at each tick (N, 4) [rad, rad/s].
        tau: the elbow torque applied from each tick to the next (N,) [N m].
        l1: length of link 1 [m]; g: gravity [m/s^2].
        window: length of the integration windows [s].

    Raises:
        IdentificationError: too few samples, or a motion that does not excite the four
            parameters.
    """
    return _solve(*_stance_rows(t, x, tau, l1, g, window), "stance")


def _stance_rows(
    t: np.ndarray, x: np.ndarray, tau: np.ndarray, l1: float, g: float, window: float
) -> tuple[np.ndarray, np.ndarray]:
    """The stance fit's equations (rows, right-hand side) of one uninterrupted record: the
    hat-weighted Lagrange equations (module docstring), each integral by the trapezoid rule on
    the samples but the torque's, exact for the held torque."""
    span = t[-1] - t[0] if len(t) else 0.0
    if not span >= 3 * window:
        raise IdentificationError(
            f"{len(t)} stance samples over {span:.3f} s, expected at least {3 * window:.3f} s "
            "of them"
        )
    th1, th2, w1, w2 = x.T
    cos2, sin2 = np.cos(th2), np.sin(th2)
    # the generalised momentum p = M_s th' and -dL/dth, each as coefficients of (a, d, e1, e2)
    zero = np.zeros_like(th1)
    p = np.hstack(
        [
            np.stack([w1, w2, zero, l1 * cos2 * (2 * w1 + w2)], axis=1),
            np.stack([zero, w1 + w2, zero, l1 * cos2 * w1], axis=1),
        ]
    )
    f = np.hstack(
        [
            np.stack([zero, zero, g * np.cos(th1), g * np.cos(th1 + th2)], axis=1),
            np.stack(
                [zero, zero, zero, l1 * sin2 * w1 * (w1 + w2) + g * np.cos(th1 + th2)], axis=1
            ),
        ]
    )
    dt = np.diff(t)

    def cumulative(y: np.ndarray, dy: np.ndarray) -> np.ndarray:  # from t[0], per column
        return np.vstack([np.zeros(y.shape[1]), np.cumsum(dy, axis=0)])

    def trapezoid(y: np.ndarray) -> np.ndarray:
        return cumulative(y, 0.5 * (y[1:] + y[:-1]) * dt[:, None])

    held = tau[:-1, None]  # int tau dt and int t tau dt, exact for the held torque
    torque = (
        cumulative(held, held * dt[:, None]),
        cumulative(held, held * 0.5 * (t[1:] ** 2 - t[:-1] ** 2)[:, None]),
    )
    # each sample i starts a window rising to sample k and falling to 0 at sample j
    k = np.searchsorted(t, t + 0.5 * window * (1 - 1e-9))
    j = np.searchsorted(t, t + window * (1 - 1e-9))
    i = np.flatnonzero(j < len(t))
    k, j = k[i], j[i]
    ti, tk, tj = (t[n][:, None] for n in (i, k, j))
    rise, fall = tk - ti, tj - tk

    def weighted(moments: tuple[np.ndarray, np.ndarray]) -> np.ndarray:  # int w y dt
        y0, y1 = moments  # int y dt and int t y dt
        up = (y1[k] - y1[i] - ti * (y0[k] - y0[i])) / rise
        down = (tj * (y0[j] - y0[k]) - (y1[j] - y1[k])) / fall
        return up + down

    big_p = trapezoid(p)
    slope = (big_p[k] - big_p[i]) / rise - (big_p[j] - big_p[k]) / fall  # int w' p dt
    rows = weighted((trapezoid(f), trapezoid(t[:, None] * f))) - slope
    rhs = weighted(torque)[:, 0]
    return np.vstack([rows[:, :4], rows[:, 4:]]), np.concatenate([np.zeros(len(i)), rhs])


def flight_mass(t: np.ndarray, q: np.ndarray, e1: float, e2: float, g: float) -> float:
    """The total mass m [kg] from flight samples: the CoM, foot + (e1 e(th1) + e2 e(th12)) / m,
    on a parabola (module docstring).

    Args:
        t: tick times (N,) [s]; q: configurations (N, 4) there.
        e1, e2: the first moments [kg m] (from :func:`stance_base`); g: gravity [m/s^2].

    Raises:
        IdentificationError: too few samples, or a flight whose posture hardly changes.
    """
    s = t - t[0]
    th1, th12 = q[:, 2], q[:, 2] + q[:, 3]
    moment = np.stack([e1 * np.cos(th1) + e2 * np.cos(th12), e1 * np.sin(th1) + e2 * np.sin(th12)])
    one, zero = np.ones_like(s), np.zeros_like(s)
    rows = np.vstack(
        [
            np.stack([one, zero, s, zero, -moment[0]], axis=1),
            np.stack([zero, one, zero, s, -moment[1]], axis=1),
        ]
    )
    rhs = np.concatenate([q[:, 0], q[:, 1] + 0.5 * g * s**2])
    inverse = _solve(rows, rhs, "flight")[4]
    if not inverse > 0:
        raise IdentificationError(f"flight fit 1/m = {inverse!r}, expected > 0")
    return float(1.0 / inverse)


def _solve(rows: np.ndarray, rhs: np.ndarray, what: str) -> np.ndarray:
    """Least squares with the columns scaled to unit norm; raises if ill-conditioned or if
    the model does not explain the data (:data:`RESIDUAL_MAX`)."""
    return _fit(rows, rhs, what)[0]


def _fit(rows: np.ndarray, rhs: np.ndarray, what: str) -> tuple[np.ndarray, float]:
    """:func:`_solve`'s solution and its residual relative to the right-hand side."""
    if len(rows) < 2 * rows.shape[1]:
        raise IdentificationError(
            f"{what} fit: {len(rows)} equations for {rows.shape[1]} parameters, expected at "
            f"least {2 * rows.shape[1]}"
        )
    scale = np.linalg.norm(rows, axis=0)
    scale[scale == 0] = 1.0
    scaled = rows / scale
    condition = float(np.linalg.cond(scaled))
    if not condition < _CONDITION_MAX:
        raise IdentificationError(
            f"{what} fit: condition number {condition:.3g}, expected < {_CONDITION_MAX:.0e} "
            "(a motion that excites every parameter)"
        )
    solution, *_ = np.linalg.lstsq(scaled, rhs, rcond=None)
    residual = float(np.linalg.norm(scaled @ solution - rhs) / np.linalg.norm(rhs))
    if not residual < RESIDUAL_MAX:
        raise IdentificationError(
            f"{what} fit: residual {residual:.2g} of the right-hand side, expected < "
            f"{RESIDUAL_MAX:.0e} (a torque applied that is not the one recorded, e.g. a "
            "saturated motor, or a motion the two-link model does not explain)"
        )
    return solution / scale, residual


class MotionRecord:
    """The controller's own record of the motion it sensed and the torque it applied, for
    the fits: phase B's ticks (pinned stance) and the first flight's.

    Every tick calls :meth:`stance` or :meth:`flight` with plain floats (the 1 kHz loop);
    ticks closer than ``spacing`` to the last one are skipped (a continuous-time law is
    called at the integrator's stages). The stance record is kept in uninterrupted pieces:
    a tick more than :data:`_GAP` after the last, or one after :meth:`interrupt` (a push),
    starts a new one; an interrupted flight record starts afresh."""

    def __init__(self, spacing: float = 0.9e-3) -> None:
        self.spacing = spacing
        self._pieces: list[list[tuple[float, ...]]] = []
        self._flight: list[tuple[float, ...]] = []
        self._broken = True  # the next stance tick starts a new piece
        self.stance_residual = math.nan  # the last stance fit's, relative to its torques

    def stance(self, t: float, x: tuple[float, float, float, float], tau: float) -> None:
        last = self._pieces[-1][-1][0] if self._pieces else -math.inf
        if self._broken or t > last + _GAP:
            self._pieces.append([])
            self._broken = False
        elif t < last + self.spacing:
            return
        self._pieces[-1].append((t, *x, tau))

    def interrupt(self) -> None:
        """An impulse the record does not hold (a push) acted now."""
        self._broken = True
        self._flight.clear()

    def flight(self, t: float, q: list[float]) -> None:
        if not self._flight or t >= self._flight[-1][0] + self.spacing:
            self._flight.append((t, *q))

    @property
    def flight_time(self) -> float:
        """Time covered by the flight samples [s]."""
        return self._flight[-1][0] - self._flight[0][0] if self._flight else 0.0

    @property
    def stance_time(self) -> float:
        """Time covered by the stance samples [s]."""
        return sum(piece[-1][0] - piece[0][0] for piece in self._pieces)

    def stance_base(self, l1: float, g: float, m: float) -> BaseParameters:
        """The stance's four base parameters fitted to the record, with the total mass ``m``
        [kg] (a prior: the pinned stance does not tell it).

        Raises:
            IdentificationError: too little or too poorly excited motion.
        """
        fits = [np.array(p) for p in self._pieces if p[-1][0] - p[0][0] >= 3 * WINDOW]
        if not fits:
            raise IdentificationError(
                f"stance record of {self.stance_time:.3f} s, expected {3 * WINDOW:.3f} s of "
                "phase B without a push"
            )
        equations = [_stance_rows(f[:, 0], f[:, 1:5], f[:, 5], l1, g, WINDOW) for f in fits]
        rows = np.vstack([e[0] for e in equations])
        rhs = np.concatenate([e[1] for e in equations])
        solution, self.stance_residual = _fit(rows, rhs, "stance")
        a, d, e1, e2 = solution.tolist()
        return BaseParameters(a, d, e1, e2, m)

    def base(self, l1: float, g: float) -> BaseParameters:
        """The five base parameters fitted to the record (module docstring).

        Raises:
            IdentificationError: too little or too poorly excited motion.
        """
        a, d, e1, e2, _ = self.stance_base(l1, g, math.nan).as_array().tolist()
        if not self._flight:
            raise IdentificationError("no flight samples, expected the flight's first ticks")
        flight = np.array(self._flight)
        m = flight_mass(flight[:, 0], flight[:, 1:], e1, e2, g)
        return BaseParameters(a, d, e1, e2, m)
