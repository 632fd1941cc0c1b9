"""Flight planning (paper section 4): landing time, theta2 paths, the rotation they produce.

In flight the CoM follows a parabola and the angular momentum L about the CoM is conserved
(eq. (7)), so the body angle obeys

    theta1dot = (L - K2(theta2) theta2dot) / K1(theta2).

For a theta2 path theta2(t) planned in time (it does not depend on L), the body angle at the
landing time t_f is therefore affine in L:

    theta1(t_f) - theta1(t0) = A L + B,   A = int dt / K1(theta2(t)),
                                           B = -int K2/K1 dtheta2,

:func:`flight_rotation`. B depends on the end points of theta2 only; A is what the path decides,
and it grows when theta2 swings towards the folded posture (K1 is small there). The exact L_d of
the lift-off planner is one division, :func:`exact_momentum` (the paper's (16) takes K1 at
theta_td for the whole flight and is only an approximation).

The path family (:class:`Theta2Path`) is a quintic from the current (theta2, theta2dot,
theta2ddot) to (theta2_td, 0, 0) at the switch time t_s, plus a fold bump ``a s^5 (1-s)^3 / max``
(zero value, rate and acceleration at both ends, peak ``a`` [rad] at s = 5/8, late enough not
to pull the just-lifted foot back to the ground), then the
hold theta2 = theta2_td until t_f: the last part is the zero dynamics of h_fl = theta2 - theta2_td,
the paper's reference (17).

Landing with the elbow moving (``FlightPlanner(..., theta2_rate_td=w)``): the phase after the
touchdown (phase A of section 5) may need the elbow still moving at the impact (with
theta2dot = 0 the impact of some gaits leaves no feasible phase A). The hold is then replaced by
the tail ``theta2_td + w T sigma^3 (sigma - 1)``, sigma = (t - t_s) / T, T = t_f - t_s: it
leaves t_s at (theta2_td, 0, 0), so the manoeuvre is unchanged, and reaches t_f at
(theta2_td, w), after t_f the rate w is kept (a late touchdown). The tail is a small excursion
(its largest is 0.105 |w| T, at sigma = 3/4) with a rate step to be built up, and the paper's
(17) becomes the zero dynamics of the time-varying output theta2 - r(t) there. Everything that
fixed the landing still holds: the posture at t_f is theta_td, so t_f (the foot height at t_f
depends on the posture only) is unchanged except for the check that the foot descends, which
uses the landing rates; theta1(t_f) stays affine in L, with A integrated over the tail as well
(B still depends on the end points only, so the tail adds nothing to it until t_f), so
:func:`exact_momentum` and the lift-off plan made with the same planner are exact for the rate
landed with. ``w = 0`` is the hold, bit for bit. A re-plan in flight builds its tail over its
own hold share of the time left, so a late re-plan asks for a larger elbow acceleration (6 w / T
at t_f); the torque check rejects it past the bound and the controller keeps the current plan.

The bump amplitude ``a`` is the one planning parameter: the planner
(:class:`FlightPlanner`) finds the interval of theta1(t_f) reachable over the amplitudes whose
path respects the torque limit and keeps elbow and tip off the ground, and solves for the
amplitude that lands in theta1_td (then checks that the foot stays above the ground until t_f).
The nominal amplitude (the one L_d is computed for) sits a fixed offset past the minimiser of A,
so that the nominal plan keeps correction authority of both signs. The low end of the interval
is physical: K1 cannot exceed its straight-arm value, so the rotation cannot be slowed much.

At a lift-off the path's initial theta2 acceleration is the one whose torque gives the free foot
an upward acceleration (a clean lift-off, DESIGN.md findings); a re-plan in flight starts from
the acceleration of the path it replaces (continuous torque).

The paper stabilises (17) alone; from a lift-off state off (17) that cannot correct theta1 (on
h_fl = 0 the torque has no say over theta1), hence the planned swing.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import NDArray

from pinhop.errors import (
    ModelError,
    NoTouchdownError,
    PlanningError,
    UnreachablePostureError,
)
from pinhop.paper.polynomial import horner
from pinhop.robot.model import Acrobot

__all__ = [
    "NoTouchdownError",
    "PlanarMaps",
    "Theta2Path",
    "UnreachablePostureError",
    "flight_rotation",
    "landing_time",
]

_FloatOrArray = float | NDArray[np.float64]
_Triple = tuple[_FloatOrArray, _FloatOrArray, _FloatOrArray]
# a float in, floats out; an array in, arrays out (the vectorised maps and the tail)
_F = TypeVar("_F", float, NDArray[np.float64])

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(48)


class PlanarMaps:
    """Vectorised K1, K2 of eq. (7) and the point kinematics, identified from Pinocchio.

    For two links with their CoMs on the link axes, K1 and K2 are affine in cos(theta2) and the
    CoM lies at ``rho1 e(theta1) + rho2 e(theta1 + theta2)`` from the foot, with ``e`` the unit
    vector at an angle. The coefficients are read from Pinocchio's centroidal map and CoM at
    two postures and checked at others, so the planner can evaluate them on whole time grids.

    Attributes:
        gravity: the model's gravitational acceleration g (downwards) [m/s^2].
    """

    def __init__(self, robot: Acrobot) -> None:
        self.l1, self.l2 = robot.params.l1, robot.params.l2
        self.gravity = float(-robot.model.gravity.linear[2])
        k_straight = robot.K(np.array([0.0, 0.0, 0.0, 0.0]))
        k_right = robot.K(np.array([0.0, 0.0, 0.0, 0.5 * math.pi]))
        self._k1 = (k_right[0], k_straight[0] - k_right[0])
        self._k2 = (k_right[1], k_straight[1] - k_right[1])
        self.rho1 = float(robot.com(np.array([0.0, 0.0, 0.0, 0.5 * math.pi]))[0])
        self.rho2 = float(robot.com(np.array([0.0, 0.0, 0.0, 0.0]))[0]) - self.rho1
        for theta1, theta2 in ((0.3, 2.1), (-1.2, -0.7), (2.5, 3.0)):
            q = np.array([0.1, -0.2, theta1, theta2])
            err_k = np.abs(np.array(robot.K(q)) - np.array(self.K(theta2))).max()
            err_r = np.abs(robot.com(q) - q[:2] - self.com_offset(theta1, theta2)).max()
            if err_k > 1e-10 or err_r > 1e-10:
                raise ModelError(
                    f"K1/K2 or CoM of the model differ from the two-link form by "
                    f"{max(err_k, err_r):.2e} at theta=({theta1}, {theta2}), expected < 1e-10 "
                    "(CoMs must lie on the link axes)"
                )

    def K(self, theta2: _F) -> tuple[_F, _F]:
        """(K1, K2)(theta2) of eq. (7) [kg m^2], vectorised."""
        c = np.cos(theta2)
        return self._k1[0] + self._k1[1] * c, self._k2[0] + self._k2[1] * c

    def dK1(self, theta2: _F) -> _F:
        """dK1/dtheta2 [kg m^2/rad], vectorised."""
        return -self._k1[1] * np.sin(theta2)

    def com_offset(self, theta1: _FloatOrArray, theta2: _FloatOrArray) -> NDArray[np.float64]:
        """CoM minus foot (x, z) [m], stacked on the last axis."""
        phi = theta1 + theta2
        return np.stack(
            [
                self.rho1 * np.cos(theta1) + self.rho2 * np.cos(phi),
                self.rho1 * np.sin(theta1) + self.rho2 * np.sin(phi),
            ],
            axis=-1,
        )

    def com_offset_rate(
        self,
        theta1: _FloatOrArray,
        theta2: _FloatOrArray,
        rate1: _FloatOrArray,
        rate2: _FloatOrArray,
    ) -> NDArray[np.float64]:
        """Time derivative of :meth:`com_offset` [m/s]."""
        phi = theta1 + theta2
        rate_phi = rate1 + rate2
        return np.stack(
            [
                -self.rho1 * np.sin(theta1) * rate1 - self.rho2 * np.sin(phi) * rate_phi,
                self.rho1 * np.cos(theta1) * rate1 + self.rho2 * np.cos(phi) * rate_phi,
            ],
            axis=-1,
        )

    def heights(self, foot_z: np.ndarray, theta1: np.ndarray, theta2: np.ndarray) -> np.ndarray:
        """Heights of foot, elbow and tip [m], shape (..., 3)."""
        elbow = foot_z + self.l1 * np.sin(theta1)
        return np.stack([foot_z, elbow, elbow + self.l2 * np.sin(theta1 + theta2)], axis=-1)


def landing_time(
    robot: Acrobot,
    q: np.ndarray,
    v: np.ndarray,
    theta_td: tuple[float, float],
    t: float = 0.0,
    maps: PlanarMaps | None = None,
    theta2_rate_td: float = 0.0,
) -> float:
    """Time t_f at which the foot reaches the ground in the posture theta_td.

    The CoM height follows z_c(t) + zdot_c (s - t) - g (s - t)^2 / 2 whatever the torque; the foot
    is on the ground in posture theta_td when that height equals the CoM offset z_r(theta_td).
    The later (descending) root is t_f; the foot must descend there with the landing rates
    theta2dot = ``theta2_rate_td`` and theta1dot = (L - K2 theta2dot) / K1 (eq. (7)).

    Args:
        robot: the acrobot.
        q: configuration (4,) at time t (flight, or at lift-off).
        v: velocity (4,) at time t.
        theta_td: touchdown posture (theta1_td, theta2_td) [rad].
        t: current time [s].
        maps: the robot's :class:`PlanarMaps` (built if omitted).
        theta2_rate_td: elbow rate at touchdown [rad/s].

    Returns:
        t_f [s], > t.

    Raises:
        NoTouchdownError: the CoM apex is too low for the foot to reach the ground in that
            posture, the landing is in the past, or the foot would not be descending there.
    """
    maps = PlanarMaps(robot) if maps is None else maps
    q, v = robot.check_q(q), robot.check_v(v)
    z_c = float(robot.com(q)[1])
    zdot_c = float(robot.com_velocity(q, v)[1])
    theta1_td, theta2_td = theta_td
    z_r = float(maps.com_offset(theta1_td, theta2_td)[1])
    gravity = maps.gravity
    disc = zdot_c**2 - 2.0 * gravity * (z_r - z_c)
    if disc < 0.0:
        apex = z_c + zdot_c**2 / (2.0 * gravity)
        raise NoTouchdownError(
            f"CoM apex {apex:.4f} m is below the CoM height {z_r:.4f} m of the foot-on-ground "
            f"posture theta_td={np.degrees(theta_td)} deg: no touchdown in that posture exists"
        )
    duration = (zdot_c + math.sqrt(disc)) / gravity
    if duration <= 0.0:
        raise NoTouchdownError(
            f"the foot-on-ground time for theta_td={np.degrees(theta_td)} deg is "
            f"{duration:.4f} s from now (t={t}), expected a landing in the future"
        )
    k1_td, k2_td = maps.K(theta2_td)
    rate2_td = float(theta2_rate_td)
    rate1_td = (robot.angular_momentum(q, v) - float(k2_td) * rate2_td) / float(k1_td)
    foot_zdot = (zdot_c - gravity * duration) - float(
        maps.com_offset_rate(theta1_td, theta2_td, rate1_td, rate2_td)[1]
    )
    if foot_zdot >= 0.0:
        raise NoTouchdownError(
            f"in posture theta_td={np.degrees(theta_td)} deg the foot would reach the ground "
            f"rising ({foot_zdot:.3f} m/s), expected it descending"
        )
    return t + duration


# the fold bump s^5 (1-s)^3 / max, peak 1 at s = 5/8: zero value, rate and acceleration at both
# ends, and late enough that the swing does not pull the just-lifted foot back to the ground
_BUMP = (16777216.0 / 84375.0) * np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -3.0, 3.0, -1.0])


@dataclass(frozen=True)
class Theta2Path:
    """A planned theta2 path: quintic plus fold bump on [t0, t_s], then the hold of theta2_td.

    With a landing rate w != 0 the hold is the tail ``theta2_td + w T sigma^3 (sigma - 1)``,
    sigma = (t - t_s) / T, T = t_f - t_s, which ends at (theta2_td, w) at t_f and keeps the rate
    w after t_f (module docstring).

    Attributes:
        t0: start time [s].
        t_s: end of the manoeuvre, start of the hold (17) or of the tail [s].
        coefficients: the path's polynomial in s = (t - t0)/(t_s - t0), lowest degree first
            (quintic plus ``fold`` times the bump) [rad].
        fold: bump amplitude a [rad].
        theta2_td: held value after t_s, the value at t_f [rad].
        rate_td: theta2dot at t_f, w [rad/s] (0: the hold).
        t_f: landing time the tail ends at [s] (needed only when ``rate_td`` != 0).
    """

    t0: float
    t_s: float
    coefficients: tuple[float, ...]
    fold: float
    theta2_td: float
    rate_td: float = 0.0
    t_f: float = math.inf
    _rate: tuple[float, ...] = field(init=False, repr=False, compare=False)
    _accel: tuple[float, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not math.isfinite(self.rate_td):
            raise PlanningError(f"rate_td={self.rate_td}, expected a finite rate [rad/s]")
        if self.rate_td != 0.0 and not (math.isfinite(self.t_f) and self.t_f > self.t_s):
            raise PlanningError(
                f"t_f={self.t_f} with t_s={self.t_s}: a landing rate {self.rate_td} rad/s needs "
                "a finite t_f > t_s for its tail"
            )
        duration = self.t_s - self.t0
        rate = npoly.polyder(self.coefficients) / duration
        object.__setattr__(self, "_rate", tuple(map(float, rate)))
        object.__setattr__(self, "_accel", tuple(map(float, npoly.polyder(rate) / duration)))

    @classmethod
    def plan(
        cls,
        t0: float,
        t_s: float,
        start: tuple[float, float, float],
        theta2_td: float,
        fold: float = 0.0,
        rate_td: float = 0.0,
        t_f: float = math.inf,
    ) -> Theta2Path:
        """The path from start = (theta2, theta2dot, theta2ddot) [rad, rad/s, rad/s^2] at t0.

        ``rate_td`` [rad/s] and ``t_f`` [s] set the tail (class docstring); the manoeuvre on
        [t0, t_s] does not depend on them.
        """
        duration = t_s - t0
        if not duration > 0.0:
            raise PlanningError(f"manoeuvre duration t_s - t0 = {duration}, expected > 0")
        p0, p1, p2 = start[0], start[1] * duration, start[2] * duration**2
        # end conditions p(1) = theta2_td, p'(1) = p''(1) = 0 for p = sum c_k s^k
        rhs = np.array([theta2_td - p0 - p1 - p2 / 2.0, -p1 - p2, -p2])
        high = np.linalg.solve(np.array([[1, 1, 1], [3, 4, 5], [6, 12, 20]], float), rhs)
        quintic = np.zeros(_BUMP.size)
        quintic[:6] = (p0, p1, p2 / 2.0, *high)
        coefficients = tuple(map(float, quintic + fold * _BUMP))
        return cls(
            float(t0),
            float(t_s),
            coefficients,
            float(fold),
            float(theta2_td),
            float(rate_td),
            float(t_f),
        )

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(theta2, theta2dot, theta2ddot) at time t, the reference of the output theta2 - r(t)."""
        if t >= self.t_s:
            if self.rate_td == 0.0:
                return self.theta2_td, 0.0, 0.0
            sigma = min((t - self.t_s) / (self.t_f - self.t_s), 1.0)
            return self._tail(sigma, max(t - self.t_f, 0.0), float(t < self.t_f))
        s = max(t - self.t0, 0.0) / (self.t_s - self.t0)
        return (
            horner(self.coefficients, s),
            horner(self._rate, s),
            horner(self._accel, s),
        )

    def _tail(self, sigma: _F, late: _F, before: _F) -> tuple[_F, _F, _F]:
        """The tail (theta2, theta2dot, theta2ddot) [rad, rad/s, rad/s^2] after t_s.

        Args:
            sigma: (t - t_s) / (t_f - t_s) clipped to [0, 1] (floats or arrays).
            late: max(t - t_f, 0) [s].
            before: 1 before t_f, 0 after it.
        """
        w, span = self.rate_td, self.t_f - self.t_s
        return (
            self.theta2_td + w * span * sigma**3 * (sigma - 1.0) + w * late,
            w * sigma**2 * (4.0 * sigma - 3.0),
            before * w * sigma * (12.0 * sigma - 6.0) / span,
        )

    def evaluate(
        self, t: _FloatOrArray
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """theta2, theta2dot, theta2ddot at times t >= t0 [rad, rad/s, rad/s^2], vectorised."""
        t = np.asarray(t, dtype=float)
        s = np.clip((t - self.t0) / (self.t_s - self.t0), 0.0, 1.0)
        held = t >= self.t_s
        tail: _Triple
        if self.rate_td == 0.0:
            tail = (self.theta2_td, 0.0, 0.0)
        else:
            sigma = np.clip((t - self.t_s) / (self.t_f - self.t_s), 0.0, 1.0)
            tail = self._tail(sigma, np.maximum(t - self.t_f, 0.0), (t < self.t_f).astype(float))
        return (
            np.where(held, tail[0], npoly.polyval(s, self.coefficients)),
            np.where(held, tail[1], npoly.polyval(s, self._rate)),
            np.where(held, tail[2], npoly.polyval(s, self._accel)),
        )


def flight_rotation(
    robot: Acrobot,
    theta2_path: Theta2Path,
    t_f: float,
    maps: PlanarMaps | None = None,
    t_start: float | None = None,
) -> tuple[float, float]:
    """theta1(t_f) - theta1(t_start) = A L + B along a planned theta2 path (from eq. (7)).

    Args:
        robot: the acrobot.
        theta2_path: the planned path.
        t_f: landing time [s], >= ``theta2_path.t_s``.
        maps: the robot's :class:`PlanarMaps` (built if omitted).
        t_start: start of the integral [s]; default the path's start t0 (the lift-off).

    Returns:
        (A [s/(kg m^2)], B [rad]): A = int dt / K1, B = -int K2/K1 theta2dot dt, by 48-point
        Gauss-Legendre on each smooth piece of the path (manoeuvre; with a landing rate the
        tail up to the path's t_f and the constant rate after it) and exactly on the hold.
    """
    maps = PlanarMaps(robot) if maps is None else maps
    path = theta2_path
    if t_f < path.t_s:
        raise PlanningError(f"{t_f=} is before the path's t_s={path.t_s}, expected later")
    start = path.t0 if t_start is None else max(float(t_start), path.t0)
    landing = max(start, path.t_s)  # (A, B) of the hold or tail after t_s
    if path.rate_td == 0.0:
        k1_td, _ = maps.K(path.theta2_td)
        a_landing, b_landing = (t_f - landing) / float(k1_td), 0.0
    else:
        breaks = np.clip([landing, path.t_f, t_f], landing, t_f)
        pieces = [_rotation_integrals(maps, path, *ends) for ends in itertools.pairwise(breaks)]
        a_landing, b_landing = (sum(piece) for piece in zip(*pieces, strict=True))
    if start >= path.t_s:
        return a_landing, b_landing
    a, b = _rotation_integrals(maps, path, start, path.t_s)
    return a + a_landing, b + b_landing


def _rotation_integrals(
    maps: PlanarMaps, path: Theta2Path, t_a: float, t_b: float
) -> tuple[float, float]:
    """(int dt / K1, -int K2/K1 theta2dot dt) over [t_a, t_b] on a smooth piece of the path."""
    half = 0.5 * (t_b - t_a)
    t = t_a + half * (1.0 + _GAUSS_NODES)
    theta2, rate2, _ = path.evaluate(t)
    k1, k2 = maps.K(theta2)
    return half * float(_GAUSS_WEIGHTS @ (1.0 / k1)), -half * float(
        _GAUSS_WEIGHTS @ (k2 / k1 * rate2)
    )
