"""Lift-off planning of the stance phase (paper section 3.2): zero dynamics, (13), t_f, d_C, U_dC.

The output is h_lo(theta, d) = phi(theta, d) - phi_d of eq. (8)
(:class:`pinhop.paper.outputs.ComElevationOutput`): phi is the elevation of the CoM seen from the
ground point P = O + (d, 0), at signed horizontal distance d from the foot O (d > 0 on the +x
side, the side the robot moves to for phi_d < 90 deg). With h_lo = 0 the CoM lies on the line
l through P at elevation phi_d, at the distance sigma from P along l fixed by the foot-to-CoM
distance R(theta2):

    sigma^2 + 2 sigma d cos(phi_d) + d^2 = R(theta2)^2,

two roots, the two inverse-kinematics branches (``branch`` = +1 / -1, sign of the square root);
on a branch theta1 = Theta1(theta2), so s = theta2 parametrises the constraint curve (the paper's
w = (theta2, theta2dot) of (12)).

Coordinates (9): chi = (xi, eta) = (h_lo, L_f h_lo, theta2, p1) with p1 = M11 theta1dot +
M12 theta2dot the momentum conjugate to theta1, the angular momentum about the foot. The stance
Lagrangian does not depend on theta1 except through gravity and the theta1 row is unactuated, so
the canonical form (10) has eta' = zeta = (theta2dot, -G1(theta)), with G1 = m g x_com (the
CoM's horizontal offset from the foot): the torque does not enter eta at all.

Zero dynamics (12). On xi = 0, p1 = alpha(s) sdot with alpha = M11 Theta1' + M12, so

    alpha(s) sddot + beta(s) sdot^2 + gamma(s) = 0,   beta = alpha', gamma = G1(Theta(s)),

and E = p1^2 / 2 + W(s), W' = alpha gamma, is conserved (Shiriaev's integral of a virtual
holonomic constraint). Equilibria sit where the CoM is above the foot (gamma = 0) and are saddles
where gamma'/alpha < 0 (a maximum of W: the "non-minimum phase" of the paper) and centres where
gamma'/alpha > 0. alpha = 0 is exactly where L_g L_f h_lo = 0 (relative degree lost).

Lift-off conditions (13): on xi = 0 and under c_lo the normal force is quadratic in sdot, lam_z
= A(s) + B(s) sdot^2, so lam_z = 0 fixes |sdot| for each s, the sign is the one that moves the
CoM up the line, and L = L_d becomes one equation f(s) = L - L_d = 0. f is defined only on part
of the circle (:class:`LiftoffStates`: a CoM point on l, a lam_z = 0 state, a touchdown in
theta_td), and the physical roots sit right next to an edge of that domain (a plain grid in s
loses them where the neighbouring sample is undefined): the edges are bisected on the condition
that fails there, f is bracketed inside each defined interval, refined by brentq, and a sign
change is a root only where |f| <= 1e-10 (not across a pole or a jump; :mod:`pinhop.paper.roots`,
:class:`ConditionSolver`). t_f is the ballistic CoM time to the height of the touchdown posture
with the foot on the ground (:func:`pinhop.paper.flight.maps.landing_time`); where its square
root has a negative argument (the apex is too low for that posture) there is no touchdown in
theta_td: the paper then keeps "only the first term" (the apex time), which lands in another
posture; we reject that d instead. L_d is the exact one for the flight planner's nominal theta2
path (:func:`pinhop.paper.flight.planner.exact_momentum`: theta1(t_f) is affine in L); the
paper's (16) (K1 taken at theta_td for the whole flight) is also reported. (16) is exact for a
theta2 that jumps to theta2_td at lift-off and is held.

U_dC (14) is integrated backward in time from x_lo on the zero dynamics, in (s, p1), until a
link reaches the ground, lam_z reaches 0, the robot comes to rest, |L_g L_f h| falls below the
singular margin or |c_lo| reaches the torque limit (:class:`LiftoffArc`).

Measured on the default robot (1 kg, 1 m uniform links) for phi_d = 60 deg, theta_td = (120,
+30) deg, on a 1 cm scan of d in [-0.6, 0.6] m: (13) has one physical solution per d (branch +1,
theta2 from -116.2 to -107.6 deg, theta2dot near 13 rad/s) for d in [-0.27, +0.03] m with the
exact L_d and [-0.27, +0.06] m with (16); below, the root crosses the singular set L_g L_f h = 0
and lam_z rises through 0 there; above, it leaves the domain where the foot would meet the ground
rising at t_f. t_f grows towards the singular set, so d_C sits on the singular margin (-0.237 m,
t_f = 0.567 s, L_d = 1.721 kg m^2/s); U_dC is a 0.1 s swing that starts with the tip near the
ground, and needs |c_lo| of 28..90 N m along it, above a 20 N m elbow (:func:`plan_liftoff` then
raises InfeasibleError); the default URDF's limit is 80 N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from pinhop.errors import InfeasibleError, PlanningError
from pinhop.paper.flight.planner import FlightPlanner
from pinhop.paper.liftoff.conditions import LiftoffState, condition_roots
from pinhop.paper.liftoff.zero_dynamics import (
    LiftoffTarget,
    ZeroDynamics,
    check_touchdown_posture,
    default_flight_planner,
)
from pinhop.robot.model import Acrobot
from pinhop.sim.events import TerminalEvent

__all__ = [
    "ARC_STOPS",
    "EDGES",
    "FAULTS",
    "LiftoffArc",
    "LiftoffPlan",
    "LiftoffSettings",
    "OffsetRange",
    "SweepPoint",
    "evaluate_offset",
    "physical_ranges",
    "plan_liftoff",
]


ARC_STOPS = ("ground", "normal_force", "rest", "singular", "torque", "duration")


class LiftoffArc:
    """U_dC of (14): the zero-dynamics arc that reaches x_lo with lam_z > 0, as a curve.

    Integrated backward in time from x_lo in w = (theta2, p1) (DOP853 with dense output). The
    arc parameter u is the time left until lift-off [s]: u = 0 is x_lo, u = ``duration`` the
    earliest point, where the backward integration stopped (``stop``: a link reached the
    ground, lam_z reached 0, the robot came to rest, |L_g L_f h| reached the singular margin,
    |c_lo| reached the torque limit, or the duration cap).

    Args:
        zd: zero dynamics of the plan's d and branch.
        liftoff: the lift-off state x_lo.
        torque_limit: |c_lo| bound on the arc [N m].
        min_decoupling: singular margin on |L_g L_f h_lo|.
        clearance: the arc stops where elbow or tip come this close to the ground [m].
        max_duration: cap on the arc duration [s].
    """

    def __init__(
        self,
        zd: ZeroDynamics,
        liftoff: LiftoffState,
        torque_limit: float,
        min_decoupling: float = 0.0,
        clearance: float = 0.0,
        max_duration: float = 3.0,
    ) -> None:
        self.zd = zd
        self.liftoff = liftoff
        w0 = np.array([liftoff.q[3], zd.momentum(liftoff.q, liftoff.v)])
        limits = {
            "ground": lambda w: (
                float(zd.robot.points(zd.configuration(w[0]))[1:, 1].min()) - clearance
            ),
            "normal_force": lambda w: self._zeroing(w)[1][1] - 1e-9 * zd.weight,
            "rest": lambda w: w[1] * w0[1],
            "singular": lambda w: abs(self._zeroing(w)[2]) - min_decoupling,
            "torque": lambda w: torque_limit - abs(self._zeroing(w)[0]),
        }
        events = []
        for limit in limits.values():

            def event(u: float, w: np.ndarray, limit=limit) -> float:
                return limit(w)

            events.append(TerminalEvent(event, -1.0))
        self._cache: tuple[bytes, tuple[float, np.ndarray, float]] | None = None
        sol = solve_ivp(
            lambda u, w: -zd.rhs(u, w),
            (0.0, max_duration),
            w0,
            method="DOP853",
            rtol=1e-11,
            atol=1e-11,
            max_step=0.005,
            events=events,
            dense_output=True,
        )
        if sol.status == -1:
            raise PlanningError(f"backward integration of the zero dynamics failed: {sol.message}")
        self.stop = "duration"
        self.duration = float(sol.t[-1])
        for kind, times in zip(limits, sol.t_events, strict=True):
            if times.size and times[0] <= self.duration:
                self.stop, self.duration = kind, float(times[0])
        self._solution = sol.sol

    def _zeroing(self, w: np.ndarray) -> tuple[float, np.ndarray, float]:
        key = w.tobytes()
        if self._cache is None or self._cache[0] != key:
            q, v = self._state(w)
            self._cache = (key, self.zd.zeroing(q, v))
        return self._cache[1]

    def _state(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q = self.zd.configuration(float(w[0]))
        tangent = self.zd.tangent(q)
        alpha = float(self.zd.robot.mass_matrix(q)[2] @ tangent)
        return q, tangent * (w[1] / alpha)

    @property
    def range(self) -> tuple[float, float]:
        """(0, duration): the arc parameter u, time left until lift-off [s]."""
        return (0.0, self.duration)

    def state(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) on the arc u seconds before lift-off (foot at the origin)."""
        if not 0.0 <= u <= self.duration:
            raise PlanningError(f"arc parameter u={u}, expected 0 <= u <= {self.duration}")
        return self._state(self._solution(u))

    @property
    def start(self) -> tuple[np.ndarray, np.ndarray]:
        """The earliest point of the arc."""
        return self.state(self.duration)

    def profile(self, samples: int = 200) -> dict[str, np.ndarray]:
        """u, c_lo, lam (x, z) and L_g L_f h sampled on the arc."""
        u = np.linspace(0.0, self.duration, samples)
        rows = [self.zd.zeroing(*self.state(x)) for x in u]
        return {
            "u": u,
            "torque": np.array([r[0] for r in rows]),
            "lam": np.array([r[1] for r in rows]),
            "decoupling": np.array([r[2] for r in rows]),
        }


@dataclass(frozen=True)
class SweepPoint:
    """t_f(d) of Fig. 3 with what limits it.

    Attributes:
        d: ground point offset [m].
        liftoff: the longest-flight physical x_lo of (13), or None.
        arc: its U_d arc (torque and singular set not stopping it), or None.
        peak_torque: largest |c_lo| on the arc [N m].
        min_decoupling: smallest |L_g L_f h_lo| on the arc.
        limit: "" if feasible, else "no solution" (no root of (13)), the fault of the roots
            when none is physical ("ground", "lam_z_rising"), or on the arc of a physical one
            "singular" (|L_g L_f h_lo| under the margin) or "torque" (|c_lo| over its share of
            the limit).
        roots: every root of (13) at d, physical or not.
    """

    d: float
    liftoff: LiftoffState | None
    arc: LiftoffArc | None
    peak_torque: float
    min_decoupling: float
    limit: str
    roots: tuple[LiftoffState, ...] = ()

    @property
    def feasible(self) -> bool:
        return not self.limit

    @property
    def t_f(self) -> float:
        return self.liftoff.t_f if self.liftoff is not None else math.nan


@dataclass(frozen=True)
class OffsetRange:
    """A range of d on a sweep where (13) has a physical solution, with what stops each end.

    Attributes:
        low: the lowest d of the range on the sweep [m].
        high: the highest d [m].
        low_stop: what stops it below ``low`` (see :func:`physical_ranges`).
        high_stop: what stops it above ``high``.
    """

    low: float
    high: float
    low_stop: str
    high_stop: str


FAULTS = {
    "ground": "elbow or tip at or under the ground",
    "lam_z_rising": "lam_z rising through 0",
}
"""What rules out a root of (13) (:attr:`LiftoffState.fault`), in words."""

EDGES = {
    "line": "no CoM point on the line l",
    "lam_z": "no lam_z = 0 state",
    "touchdown": "no touchdown in theta_td (apex too low, or the foot meets the ground rising)",
    "": "the end of the theta2 range",
}
"""The edges of the domain of (13) (:data:`CONDITION_EDGES`), in words."""


def _stop(inside: LiftoffState, outside: SweepPoint | None) -> str:
    """What ends the physical solutions between a lift-off and the next sweep point."""
    if outside is None:
        return "the end of the sweep"
    if outside.roots:
        near = min(outside.roots, key=lambda x: abs(x.q[3] - inside.q[3]))
        crossed = near.decoupling * inside.decoupling < 0.0
        return FAULTS[near.fault] + (", past the singular set L_g L_f h = 0" if crossed else "")
    return f"no root: it leaves the domain of (13) where there is {EDGES[inside.edge]}"


def physical_ranges(sweep: list[SweepPoint]) -> list[OffsetRange]:
    """The ranges of consecutive d of a sweep where (13) has a physical solution.

    Each end's stop, in words: the fault of the nearest root at the next d (:data:`FAULTS`,
    noting a crossing of the singular set L_g L_f h_lo = 0), or, where (13) has no root there,
    the domain edge the last root was next to (:data:`EDGES`), or the end of the sweep.
    """
    points = sorted(sweep, key=lambda p: p.d)
    ranges = []
    k = 0
    while k < len(points):
        if points[k].liftoff is None:
            k += 1
            continue
        first = k
        while k + 1 < len(points) and points[k + 1].liftoff is not None:
            k += 1
        low, high = points[first], points[k]
        below = points[first - 1] if first > 0 else None
        above = points[k + 1] if k + 1 < len(points) else None
        if low.liftoff is not None and high.liftoff is not None:
            ranges.append(
                OffsetRange(low.d, high.d, _stop(low.liftoff, below), _stop(high.liftoff, above))
            )
        k += 1
    return ranges


@dataclass(frozen=True)
class LiftoffSettings:
    """Settings of :func:`plan_liftoff`.

    Attributes:
        momentum_rule: "exact" (L_d for the flight planner's nominal path) or "eq16".
        torque_margin: share of the torque limit c_lo may use on the planned arc [-].
        min_decoupling: singular margin on |L_g L_f h_lo| along the arc.
        clearance: the arc starts where elbow or tip come this close to the ground [m].
    """

    momentum_rule: str = "exact"
    torque_margin: float = 0.75
    min_decoupling: float = 0.05
    clearance: float = 0.05


def evaluate_offset(
    robot: Acrobot,
    target: LiftoffTarget,
    d: float,
    planner: FlightPlanner,
    settings: LiftoffSettings,
) -> SweepPoint:
    """Solve (13) at one d and rank it against the torque limit and the singular margin."""
    roots = tuple(condition_roots(robot, target, d, planner, settings.momentum_rule))
    solutions = [x for x in roots if not x.fault]
    if not solutions:
        limit = max(roots, key=lambda x: x.t_f).fault if roots else "no solution"
        return SweepPoint(d, None, None, math.nan, math.nan, limit, roots)
    liftoff = max(solutions, key=lambda x: x.t_f)
    zd = ZeroDynamics(robot, d, target.phi_d, liftoff.branch)
    arc = LiftoffArc(zd, liftoff, math.inf, 0.0, settings.clearance)
    profile = arc.profile()
    peak = float(np.abs(profile["torque"]).max())
    least = float(np.abs(profile["decoupling"]).min())
    limit = ""
    if least < settings.min_decoupling:
        limit = "singular"
    elif peak > settings.torque_margin * robot.torque_limit:
        limit = "torque"
    return SweepPoint(d, liftoff, arc, peak, least, limit, roots)


@dataclass(frozen=True)
class LiftoffPlan:
    """The stance plan: d_C, x_lo, t_f, L_d and the arc U_dC.

    Attributes:
        target: phi_d and theta_td.
        d: the chosen offset d_C [m].
        liftoff: x_lo at d_C.
        arc: U_dC, stopped by the ground, lam_z, rest, the singular margin or the torque limit.
        zero_dynamics: the zero dynamics at d_C.
        sweep: t_f(d) (Fig. 3).
        limit: what bounds d_C: "interior" (a maximum of t_f) or the limit met next to it.
        settings: the planning settings.
    """

    target: LiftoffTarget
    d: float
    liftoff: LiftoffState
    arc: LiftoffArc
    zero_dynamics: ZeroDynamics
    sweep: list[SweepPoint]
    limit: str
    settings: LiftoffSettings = field(default_factory=LiftoffSettings)

    @property
    def t_f(self) -> float:
        """Planned flight time [s]."""
        return self.liftoff.t_f

    @property
    def desired_momentum(self) -> float:
        """L_d [kg m^2/s]."""
        return self.liftoff.desired_momentum


def plan_liftoff(
    robot: Acrobot,
    phi_d: float,
    theta_td: tuple[float, float],
    ds: np.ndarray | None = None,
    settings: LiftoffSettings | None = None,
    planner: FlightPlanner | None = None,
) -> LiftoffPlan:
    """Plan the lift-off: t_f(d) over ``ds``, d_C maximising t_f, x_lo and U_dC.

    The coarse maximum over ``ds`` is refined: between its neighbours by a bounded scalar search
    if it is interior, else by bisection towards the limit it sits on.

    Args:
        robot: the acrobot.
        phi_d: lift-off direction, in (0, pi) [rad].
        theta_td: touchdown posture (theta1_td, theta2_td) [rad], our convention.
        ds: coarse offsets [m] (default -0.6 .. 0.6 m in 5 cm steps).
        settings: planning settings.
        planner: flight planner whose nominal path defines the exact L_d.

    Raises:
        InfeasibleError: bad phi_d or theta_td, or no d gives a feasible lift-off.
    """
    target = LiftoffTarget(float(phi_d), (float(theta_td[0]), float(theta_td[1])))
    check_touchdown_posture(robot, target.theta_td)
    settings = LiftoffSettings() if settings is None else settings
    planner = default_flight_planner(robot, target.theta_td) if planner is None else planner
    ds = np.linspace(-0.6, 0.6, 25) if ds is None else np.asarray(ds, dtype=float)
    sweep = [evaluate_offset(robot, target, float(d), planner, settings) for d in ds]
    feasible = [k for k, p in enumerate(sweep) if p.feasible]
    if not feasible:
        found = [p for p in sweep if p.liftoff is not None]
        detail = (
            "; solutions of (13) exist for d in "
            f"[{found[0].d:.3f}, {found[-1].d:.3f}] m but need |c_lo| up to "
            f"{min(p.peak_torque for p in found):.1f} N m or more on U_d (limit "
            f"{settings.torque_margin:.2f} x {robot.torque_limit:.1f} N m) or come within the "
            f"singular margin {settings.min_decoupling}"
            if found
            else ""
        )
        raise InfeasibleError(
            f"no d in [{ds[0]:.3f}, {ds[-1]:.3f}] m gives a feasible lift-off for "
            f"phi_d={math.degrees(phi_d):.2f} deg, theta_td={np.degrees(theta_td)} deg{detail}"
        )
    best = max(feasible, key=lambda k: sweep[k].t_f)
    chosen, limit = _refine(robot, target, planner, settings, sweep, best)
    assert chosen.arc is not None and chosen.liftoff is not None, "a feasible point has both"
    zd = chosen.arc.zd
    arc = LiftoffArc(
        zd, chosen.liftoff, robot.torque_limit, settings.min_decoupling, settings.clearance
    )
    return LiftoffPlan(target, chosen.d, chosen.liftoff, arc, zd, sweep, limit, settings)


def _refine(
    robot: Acrobot,
    target: LiftoffTarget,
    planner: FlightPlanner,
    settings: LiftoffSettings,
    sweep: list[SweepPoint],
    best: int,
) -> tuple[SweepPoint, str]:
    """Refine the coarse maximum of t_f: an interior maximum, or the limit next to it."""

    def at(d: float) -> SweepPoint:
        return evaluate_offset(robot, target, d, planner, settings)

    neighbours = [k for k in (best - 1, best + 1) if 0 <= k < len(sweep)]
    if len(neighbours) == 2 and all(sweep[k].feasible for k in neighbours):
        result = minimize_scalar(
            lambda d: -at(d).t_f,
            bounds=(sweep[neighbours[0]].d, sweep[neighbours[1]].d),
            method="bounded",
            options={"xatol": 1e-4},
        )
        point = at(float(result.x))
        return (point, "interior") if point.feasible else (sweep[best], "interior")
    candidates = [(sweep[best], "edge of the searched range")]
    for k in neighbours:
        if sweep[k].feasible:
            continue
        inside, outside = sweep[best], sweep[k]
        for _ in range(8):  # bisection towards the limit, to 1/256 of the grid step
            middle = at(0.5 * (inside.d + outside.d))
            inside, outside = (middle, outside) if middle.feasible else (inside, middle)
        candidates.append((inside, outside.limit))
    return max(candidates, key=lambda c: c[0].t_f)
