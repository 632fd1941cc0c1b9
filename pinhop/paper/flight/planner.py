"""The flight planner of section 4: the theta2 path that lands in theta_td at the ballistic landing
time, and the exact L_d it needs (:mod:`pinhop.paper.flight.maps` explains the maps and the path
family).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import polynomial as npoly
from scipy.optimize import brentq

from pinhop.errors import InfeasibleError, PlanningError
from pinhop.paper.flight.maps import (
    _BUMP,
    _GAUSS_NODES,
    _GAUSS_WEIGHTS,
    PlanarMaps,
    Theta2Path,
    UnreachablePostureError,
    flight_rotation,
    landing_time,
)
from pinhop.robot.model import Acrobot

__all__ = ["FlightPlan", "FlightPlanner", "ballistic_liftoff_state", "exact_momentum"]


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
    planned x_lo of section 3 (:mod:`pinhop.paper.liftoff`) that needs no stance phase.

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
