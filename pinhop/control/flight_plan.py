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
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import NDArray
from scipy.optimize import brentq

from pinhop.errors import InfeasibleError, ModelError, PlanningError
from pinhop.model import Acrobot

__all__ = [
    "FlightPlan",
    "FlightPlanner",
    "NoTouchdownError",
    "PlanarMaps",
    "Theta2Path",
    "UnreachablePostureError",
    "ballistic_liftoff_state",
    "exact_momentum",
    "flight_rotation",
    "landing_time",
]

_FloatOrArray = float | NDArray[np.float64]
_Triple = tuple[_FloatOrArray, _FloatOrArray, _FloatOrArray]
# a float in, floats out; an array in, arrays out (the vectorised maps and the tail)
_F = TypeVar("_F", float, NDArray[np.float64])

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(48)


class NoTouchdownError(InfeasibleError):
    """The CoM parabola never brings the foot to the ground in the touchdown posture."""


class UnreachablePostureError(InfeasibleError):
    """theta1_td lies outside the interval of theta1(t_f) the planner can reach.

    Attributes:
        interval: reachable (low, high) interval of theta1(t_f) [rad].
        target: the requested theta1_td [rad].
    """

    def __init__(self, message: str, interval: tuple[float, float], target: float) -> None:
        super().__init__(message)
        self.interval = interval
        self.target = target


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
        self.l1, self.l2 = robot.params.lengths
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


def _horner(coefficients: tuple[float, ...], s: float) -> float:
    value = 0.0
    for c in reversed(coefficients):
        value = value * s + c
    return value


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
            _horner(self.coefficients, s),
            _horner(self._rate, s),
            _horner(self._accel, s),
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


@dataclass(frozen=True)
class FlightPlan:
    """A flight plan from a state at t0 to the touchdown posture at t_f.

    Attributes:
        path: the planned theta2 path.
        t_f: planned landing time [s].
        momentum: angular momentum L about the CoM [kg m^2/s].
        theta1_0: theta1 at t0 [rad].
        theta1_f: planned theta1(t_f) [rad] (= theta1_td when reachable).
        interval: reachable interval of theta1(t_f) [rad].
        reachable: whether theta1_td lies in the interval.
        peak_torque: largest |tau| along the plan [N m].
        min_clearance: lowest foot height strictly between t0 and t_f [m] (the other points
            stay higher than ``min_body_height``).
        min_body_height: lowest height of elbow and tip over the flight [m].
        grid: time samples of the plan [s].
        theta1: theta1 on the grid [rad].
        theta2: theta2 on the grid [rad].
        tau: feed-forward torque on the grid [N m].
        foot_height: foot height on the grid [m].
    """

    path: Theta2Path
    t_f: float
    momentum: float
    theta1_0: float
    theta1_f: float
    interval: tuple[float, float]
    reachable: bool
    peak_torque: float
    min_clearance: float
    min_body_height: float
    grid: np.ndarray
    theta1: np.ndarray
    theta2: np.ndarray
    tau: np.ndarray
    foot_height: np.ndarray


@dataclass(frozen=True)
class _Candidate:
    """A path evaluated on the time grid."""

    path: Theta2Path
    theta1_f: float
    theta1: np.ndarray
    theta2: np.ndarray
    tau: np.ndarray
    foot_height: np.ndarray
    min_clearance: float
    min_body_height: float
    peak_torque: float


class FlightPlanner:
    """Plans the theta2 path that lands in theta_td at t_f, with its reachability.

    Args:
        robot: the acrobot.
        theta_td: touchdown posture (theta1_td, theta2_td) [rad] (our convention).
        hold_fraction: share of the remaining flight spent holding theta2_td on (17) [-].
        nominal_fold: fold amplitude of the nominal path [rad]; default (None) the amplitude
            that minimises A = int dt / K1 (the path that dwells longest near the straight arm,
            where K1 is largest) plus ``fold_offset``: the nominal plan then sits away from
            the extremum of theta1(t_f), with correction authority of both signs.
        fold_offset: offset of the default nominal amplitude from the minimiser of A [rad].
        fold_range: (low, high) amplitudes the planner may use [rad].
        torque_margin: share of the URDF torque limit a plan may use (the rest is left to the
            feedback) [-].
        liftoff_foot_acceleration: upward foot acceleration the first torque must give at a
            lift-off (clean lift-off, DESIGN.md findings) [m/s^2].
        samples: time samples for the torque and clearance checks.
        theta2_rate_td: elbow rate theta2dot at touchdown [rad/s]; 0 holds theta2_td on (17),
            else the hold is the tail that builds the rate up (module docstring), which then
            needs ``hold_fraction`` > 0.
    """

    def __init__(
        self,
        robot: Acrobot,
        theta_td: tuple[float, float],
        hold_fraction: float = 0.25,
        nominal_fold: float | None = None,
        fold_offset: float = 1.0,
        fold_range: tuple[float, float] = (-2.5, 2.5),
        torque_margin: float = 0.8,
        liftoff_foot_acceleration: float = 3.0,
        samples: int = 121,
        theta2_rate_td: float = 0.0,
    ) -> None:
        if not 0.0 <= hold_fraction < 1.0:
            raise PlanningError(f"{hold_fraction=}, expected 0 <= hold_fraction < 1")
        if not math.isfinite(theta2_rate_td):
            raise PlanningError(f"{theta2_rate_td=}, expected a finite rate [rad/s]")
        if theta2_rate_td != 0.0 and hold_fraction == 0.0:
            raise PlanningError(
                f"{theta2_rate_td=} rad/s with {hold_fraction=}: the landing rate is built up "
                "in the hold, expected hold_fraction > 0"
            )
        if nominal_fold is not None and not fold_range[0] <= nominal_fold <= fold_range[1]:
            raise PlanningError(f"{nominal_fold=} outside {fold_range=}, expected inside")
        if not 0.0 < torque_margin <= 1.0:
            raise PlanningError(f"{torque_margin=}, expected 0 < torque_margin <= 1")
        self.robot = robot
        self.maps = PlanarMaps(robot)
        self.theta_td = (float(theta_td[0]), float(theta_td[1]))
        self.hold_fraction = hold_fraction
        self.nominal_fold = nominal_fold
        self.fold_offset = fold_offset
        self.fold_range = (float(fold_range[0]), float(fold_range[1]))
        self.fold_grid = np.linspace(*fold_range, 41)
        self.torque_bound = torque_margin * robot.torque_limit
        self.liftoff_foot_acceleration = liftoff_foot_acceleration
        self.samples = samples
        self.theta2_rate_td = float(theta2_rate_td)

    # ------------------------------------------------------------------ pieces
    def landing_time(self, q: np.ndarray, v: np.ndarray, t: float = 0.0) -> float:
        """:func:`landing_time` in posture theta_td with this planner's landing rate [s]."""
        return landing_time(self.robot, q, v, self.theta_td, t, self.maps, self.theta2_rate_td)

    def liftoff_torque(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float]:
        """(tau [N m], theta2ddot [rad/s^2]) that give the foot the clean lift-off acceleration.

        In flight the foot's vertical acceleration and theta2ddot are both affine in tau.
        """
        a0 = self.robot.flight_acceleration(q, v, 0.0)
        a1 = self.robot.flight_acceleration(q, v, 1.0)
        tau = (self.liftoff_foot_acceleration - a0[1]) / (a1[1] - a0[1])
        return float(tau), float(a0[3] + (a1[3] - a0[3]) * tau)

    def liftoff_acceleration(self, q: np.ndarray, v: np.ndarray) -> float:
        """theta2ddot whose torque gives the foot the clean lift-off acceleration [rad/s^2]."""
        return self.liftoff_torque(q, v)[1]

    def nominal_path(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        t_f: float,
        theta2ddot: float | None = None,
        fold: float | None = None,
    ) -> Theta2Path:
        """The path family member from the state (q, v) at t.

        Args:
            t: current time [s].
            q: configuration (4,).
            v: velocity (4,).
            t_f: landing time [s].
            theta2ddot: initial theta2 acceleration [rad/s^2]; default the clean lift-off one.
            fold: bump amplitude [rad]; default :meth:`nominal_fold_for` this state.
        """
        if theta2ddot is None:
            theta2ddot = self.liftoff_acceleration(q, v)
        t_s = t + (1.0 - self.hold_fraction) * (t_f - t)
        start = (float(q[3]), float(v[3]), float(theta2ddot))
        if fold is None:
            fold = self.nominal_fold_for(t, t_s, start, t_f)
        return Theta2Path.plan(t, t_s, start, self.theta_td[1], fold, self.theta2_rate_td, t_f)

    def nominal_fold_for(
        self, t: float, t_s: float, start: tuple[float, float, float], t_f: float
    ) -> float:
        """The nominal fold amplitude for a path from ``start`` at t [rad].

        ``nominal_fold`` if set, else the minimiser of A = int dt / K1 over ``fold_range`` plus
        ``fold_offset`` (clipped to the range). The minimiser is the best amplitude of the fold
        grid refined by brentq on dA/dfold = int -K1'(theta2) bump / K1^2 dt, so that it is
        smooth in the state (the lift-off planner solves L = L_d through it).
        """
        if self.nominal_fold is not None:
            return self.nominal_fold
        half = 0.5 * (t_s - t)
        s = 0.5 * (1.0 + _GAUSS_NODES)
        base = npoly.polyval(s, Theta2Path.plan(t, t_s, start, self.theta_td[1]).coefficients)
        bump = npoly.polyval(s, _BUMP)

        def gain(fold: float) -> float:  # A of the manoeuvre (the hold does not depend on it)
            return half * float(_GAUSS_WEIGHTS @ (1.0 / self.maps.K(base + fold * bump)[0]))

        def slope(fold: float) -> float:
            theta2 = base + fold * bump
            k1 = self.maps.K(theta2)[0]
            return -half * float(_GAUSS_WEIGHTS @ (self.maps.dK1(theta2) * bump / k1**2))

        grid = self.fold_grid
        k = int(np.argmin([gain(fold) for fold in grid]))
        low, high = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
        best = brentq(slope, low, high, xtol=1e-14) if slope(low) < 0.0 < slope(high) else grid[k]
        return float(np.clip(best + self.fold_offset, *self.fold_range))

    def _evaluate(self, path: Theta2Path, t_f: float, q: np.ndarray, v: np.ndarray) -> _Candidate:
        """Roll the path out: theta1 from (7), the CoM parabola, torque from Pinocchio."""
        robot, maps = self.robot, self.maps
        momentum = robot.angular_momentum(q, v)
        grid = np.linspace(path.t0, t_f, self.samples)
        theta2, rate2, accel2 = path.evaluate(grid)
        k1, k2 = maps.K(theta2)
        rate1 = (momentum - k2 * rate2) / k1
        a, b = flight_rotation(robot, path, t_f, maps)
        theta1_f = float(q[2]) + a * momentum + b
        # theta1 on the grid by trapezoids, its drift (O(h^2)) removed so it ends on theta1_f
        steps = np.diff(grid) * 0.5 * (rate1[1:] + rate1[:-1])
        theta1 = float(q[2]) + np.concatenate([[0.0], np.cumsum(steps)])
        theta1 += (theta1_f - theta1[-1]) * (grid - grid[0]) / (grid[-1] - grid[0])
        dt = grid - path.t0
        com = robot.com(q)
        com_vel = robot.com_velocity(q, v)
        com_z = com[1] + com_vel[1] * dt - 0.5 * maps.gravity * dt**2
        com_xz = np.stack([com[0] + com_vel[0] * dt, com_z], axis=-1)
        com_vel_xz = np.stack(
            [np.full_like(dt, com_vel[0]), com_vel[1] - maps.gravity * dt], axis=-1
        )
        foot = com_xz - maps.com_offset(theta1, theta2)
        foot_vel = com_vel_xz - maps.com_offset_rate(theta1, theta2, rate1, rate2)
        heights = maps.heights(foot[:, 1], theta1, theta2)
        tau = np.empty_like(grid)
        for k in range(grid.size):
            qk = np.array([foot[k, 0], foot[k, 1], theta1[k], theta2[k]])
            vk = np.array([foot_vel[k, 0], foot_vel[k, 1], rate1[k], rate2[k]])
            free = robot.flight_acceleration(qk, vk, 0.0)[3]
            unit = robot.flight_acceleration(qk, vk, 1.0)[3] - free
            tau[k] = (accel2[k] - free) / unit
        return _Candidate(
            path=path,
            theta1_f=theta1_f,
            theta1=theta1,
            theta2=theta2,
            tau=tau,
            foot_height=heights[:, 0],
            min_clearance=float(heights[1:-1, 0].min()),
            min_body_height=float(heights[:, 1:].min()),
            peak_torque=float(np.abs(tau).max()),
        )

    def nominal_margins(self, q: np.ndarray, v: np.ndarray) -> tuple[float, float, float]:
        """(peak torque [N m], lowest elbow or tip height [m], lowest foot height before t_f
        [m]) of the nominal path from a lift-off state (q, v): what :meth:`plan` checks.

        Raises:
            NoTouchdownError: no touchdown in posture theta_td exists.
        """
        t_f = self.landing_time(q, v)
        candidate = self._evaluate(self.nominal_path(0.0, q, v, t_f), t_f, q, v)
        return candidate.peak_torque, candidate.min_body_height, candidate.min_clearance

    def _feasible(self, candidate: _Candidate) -> bool:
        """Torque within the bound and elbow and tip above the ground.

        The foot clearance is checked on the chosen path only: a path that misses theta1_td
        puts the foot on the ground before or after t_f by construction.
        """
        return candidate.peak_torque <= self.torque_bound and candidate.min_body_height > 0.0

    # ------------------------------------------------------------------ planning
    def plan(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        theta2ddot: float | None = None,
        strict: bool = True,
    ) -> FlightPlan:
        """Plan from the state (q, v) at time t (a lift-off or any flight state).

        Args:
            t: current time [s].
            q: configuration (4,).
            v: velocity (4,).
            theta2ddot: initial theta2 acceleration [rad/s^2] (continuity when re-planning);
                default the clean lift-off acceleration.
            strict: raise when theta1_td is unreachable; else return the plan that lands
                nearest to it (``reachable`` False).

        Raises:
            NoTouchdownError: no touchdown in posture theta_td exists.
            UnreachablePostureError: theta1_td is outside the reachable interval (strict).
            InfeasibleError: no path of the family respects the torque limit and the ground.
        """
        q, v = self.robot.check_q(q), self.robot.check_v(v)
        t_f = self.landing_time(q, v, t)
        if theta2ddot is None:
            tau, theta2ddot = self.liftoff_torque(q, v)
            if abs(tau) > self.torque_bound:
                raise InfeasibleError(
                    f"a clean lift-off (foot acceleration {self.liftoff_foot_acceleration} m/s^2"
                    f" upwards) needs tau = {tau:.2f} N m at this state, beyond the plan's bound "
                    f"{self.torque_bound:.2f} N m (with tau = 0 the foot accelerates at "
                    f"{self.robot.flight_acceleration(q, v, 0.0)[1]:.2f} m/s^2)"
                )

        def candidate(fold: float) -> _Candidate:
            return self._evaluate(self.nominal_path(t, q, v, t_f, theta2ddot, fold), t_f, q, v)

        nominal = self.nominal_path(t, q, v, t_f, theta2ddot).fold
        segment = self._feasible_segment(candidate, nominal)
        ends = np.array([c.theta1_f for c in segment])
        interval = (float(ends.min()), float(ends.max()))
        target = self.theta_td[0]
        reachable = interval[0] <= target <= interval[1]
        if reachable:
            chosen = self._solve(segment, candidate, nominal, t, q, v, t_f, theta2ddot)
        elif strict:
            raise UnreachablePostureError(
                f"theta1_td={math.degrees(target):.3f} deg is outside the reachable interval "
                f"[{math.degrees(interval[0]):.3f}, {math.degrees(interval[1]):.3f}] deg of "
                f"theta1(t_f) (t_f - t = {t_f - t:.4f} s, L = "
                f"{self.robot.angular_momentum(q, v):.4f} kg m^2/s)",
                interval,
                target,
            )
        else:
            chosen = segment[int(np.abs(ends - target).argmin())]
        return FlightPlan(
            path=chosen.path,
            t_f=t_f,
            momentum=self.robot.angular_momentum(q, v),
            theta1_0=float(q[2]),
            theta1_f=chosen.theta1_f,
            interval=interval,
            reachable=reachable,
            peak_torque=chosen.peak_torque,
            min_clearance=chosen.min_clearance,
            min_body_height=chosen.min_body_height,
            grid=np.linspace(t, t_f, self.samples),
            theta1=chosen.theta1,
            theta2=chosen.theta2,
            tau=chosen.tau,
            foot_height=chosen.foot_height,
        )

    def _feasible_segment(
        self, candidate: Callable[[float], _Candidate], nominal_fold: float
    ) -> list[_Candidate]:
        """The feasible amplitudes around the nominal one, in increasing order of fold.

        The fold grid (with the nominal amplitude) is scanned, the contiguous feasible run
        nearest the nominal amplitude kept, and each end refined by bisection towards the first
        infeasible grid amplitude.
        """
        folds = np.unique(np.append(self.fold_grid, nominal_fold))
        grid = [candidate(fold) for fold in folds]
        feasible = np.array([self._feasible(c) for c in grid])
        if not feasible.any():
            best = min(grid, key=lambda c: c.peak_torque)
            raise InfeasibleError(
                f"no fold amplitude in [{folds[0]}, {folds[-1]}] rad keeps "
                f"|tau| <= {self.torque_bound:.2f} N m and elbow and tip off the ground (best: "
                f"peak torque {best.peak_torque:.2f} N m, body height "
                f"{best.min_body_height:.4f} m)"
            )
        indices = np.flatnonzero(feasible)
        nominal = int(np.searchsorted(folds, nominal_fold))
        low = high = int(indices[np.abs(indices - nominal).argmin()])
        while low > 0 and feasible[low - 1]:
            low -= 1
        while high < feasible.size - 1 and feasible[high + 1]:
            high += 1
        segment = grid[low : high + 1]
        if low > 0:
            segment.insert(0, self._refine_edge(candidate, grid[low], grid[low - 1]))
        if high < feasible.size - 1:
            segment.append(self._refine_edge(candidate, grid[high], grid[high + 1]))
        return segment

    def _refine_edge(
        self,
        candidate: Callable[[float], _Candidate],
        inside: _Candidate,
        outside: _Candidate,
        steps: int = 6,
    ) -> _Candidate:
        """The feasible amplitude nearest the edge between two grid amplitudes (bisection)."""
        for _ in range(steps):
            middle = candidate(0.5 * (inside.path.fold + outside.path.fold))
            if self._feasible(middle):
                inside = middle
            else:
                outside = middle
        return inside

    def _solve(
        self,
        segment: list[_Candidate],
        candidate: Callable[[float], _Candidate],
        nominal_fold: float,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        t_f: float,
        theta2ddot: float,
    ) -> _Candidate:
        """The amplitude nearest the nominal one whose theta1(t_f) is theta1_td (brentq)."""
        target = self.theta_td[0]
        miss = np.array([c.theta1_f - target for c in segment])
        exact = [c for c, m in zip(segment, miss, strict=True) if m == 0.0]
        if exact:
            return exact[0]
        brackets = [k for k in range(len(segment) - 1) if miss[k] * miss[k + 1] < 0.0]
        folds = [c.path.fold for c in segment]
        k = min(brackets, key=lambda k: abs(0.5 * (folds[k] + folds[k + 1]) - nominal_fold))
        momentum = self.robot.angular_momentum(q, v)

        def theta1_miss(fold: float) -> float:
            path = self.nominal_path(t, q, v, t_f, theta2ddot, fold)
            a, b = flight_rotation(self.robot, path, t_f, self.maps)
            return float(q[2]) + a * momentum + b - target

        chosen = candidate(brentq(theta1_miss, folds[k], folds[k + 1], xtol=1e-12))
        if not (self._feasible(chosen) and chosen.min_clearance > 0.0):
            raise InfeasibleError(
                f"the fold {chosen.path.fold:.4f} rad that lands in theta1_td breaks a limit "
                f"(peak torque {chosen.peak_torque:.2f} N m, body height "
                f"{chosen.min_body_height:.4f} m, foot clearance {chosen.min_clearance:.4f} m "
                "before t_f)"
            )
        return chosen


def exact_momentum(
    robot: Acrobot,
    q: np.ndarray,
    v: np.ndarray,
    theta_td: tuple[float, float],
    planner: FlightPlanner | None = None,
) -> float:
    """The exact L_d that lands in theta_td along the nominal flight path from a lift-off state.

    The paper's (16) approximates A by t_f / K1(theta_td); here A and B come from the nominal
    path itself (:func:`flight_rotation`), so L_d = (theta1_td - theta1_lo - B) / A, also with
    the planner's landing rate (its tail is part of the path).

    Args:
        robot: the acrobot.
        q: lift-off configuration (4,).
        v: lift-off velocity (4,) (its CoM velocity sets t_f; its L sets the clean lift-off
            acceleration of the path).
        theta_td: touchdown posture (theta1_td, theta2_td) [rad].
        planner: planner whose path family to use (default settings if omitted).
    """
    planner = FlightPlanner(robot, theta_td) if planner is None else planner
    t_f = planner.landing_time(q, v)
    path = planner.nominal_path(0.0, robot.check_q(q), robot.check_v(v), t_f)
    a, b = flight_rotation(robot, path, t_f, planner.maps)
    return (planner.theta_td[0] - float(q[2]) - b) / a


def ballistic_liftoff_state(
    robot: Acrobot,
    theta1: float,
    speed: float,
    phi: float,
    theta2_bracket: tuple[float, float],
    planner: FlightPlanner,
) -> tuple[np.ndarray, np.ndarray]:
    """A lift-off state (foot on the ground, at rest) that pairs with the exact L_d.

    The CoM moves at ``speed`` in the direction ``phi`` and the angular momentum is the exact
    L_d of the planner's nominal path: theta2 is solved for (theta1 fixed). A stand-in for the
    planned x_lo of section 3 (:mod:`pinhop.control.liftoff`) that needs no stance phase.

    Args:
        robot: the acrobot.
        theta1: link-1 angle at lift-off [rad].
        speed: CoM speed [m/s].
        phi: CoM velocity direction from +x [rad].
        theta2_bracket: interval of theta2 scanned for the solution (the first one found is
            returned) [rad].
        planner: the flight planner (its touchdown posture and path family).

    Returns:
        (q, v) at lift-off.
    """

    def state(theta2: float) -> tuple[np.ndarray, np.ndarray]:
        q = np.array([0.0, 0.0, theta1, theta2])
        jac = robot.com_jacobian(q)[:, 2:]
        rates = np.linalg.solve(jac, speed * np.array([math.cos(phi), math.sin(phi)]))
        return q, np.array([0.0, 0.0, rates[0], rates[1]])

    def momentum_miss(theta2: float) -> float:
        q, v = state(theta2)
        return robot.angular_momentum(q, v) - exact_momentum(robot, q, v, planner.theta_td, planner)

    grid = np.linspace(*theta2_bracket, 61)
    misses = []
    for theta2 in grid:
        try:
            misses.append(momentum_miss(theta2))
        except (InfeasibleError, np.linalg.LinAlgError):
            misses.append(math.nan)
    miss = np.array(misses)
    changes = np.flatnonzero(miss[:-1] * miss[1:] < 0.0)
    if changes.size == 0:
        raise PlanningError(
            f"L - L_d does not change sign on theta2 in {np.degrees(theta2_bracket)} deg "
            f"(theta1={math.degrees(theta1):.2f} deg, speed={speed} m/s): no lift-off state "
            "with that CoM velocity pairs with the exact L_d there"
        )
    k = int(changes[0])
    return state(brentq(momentum_miss, grid[k], grid[k + 1], xtol=1e-14))
