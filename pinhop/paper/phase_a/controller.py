"""Phase A after touchdown (section 5.2.2): from the post-impact state to rest at x_eq.

What the paper asks, and why we changed the method. The paper zeroes h = x_G - x_O (the CoM
above the foot) while theta2 follows a quadratic curve from theta2_td to theta2_eq over T_a.
That asks one actuator for two outputs, and with x_G = x_O held the angular momentum about the
foot that the impact leaves, L_O, could never go: gravity is the only external torque about the
foot, dL_O/dt = -m g (x_G - x_O) (the contact force acts at the foot). We keep the purpose (rest
at an equilibrium with the CoM above the foot, within T_a, lam_z >= lam_min and inside the
friction cone throughout, through the QP) and let gravity remove L_O on purpose:

1. Vault. After the impact the CoM is behind (or ahead of) the foot and moves towards the
   point above it. With theta2 held fixed the stance robot is one rigid body pivoting on the
   foot: its energy E is conserved and it comes to rest exactly above the foot if and only if
   E = m g rho(theta2*), with rho the foot-CoM distance of the posture theta2* (its potential
   energy at the top). The vault is that separatrix motion: gravity removes L_O while the CoM
   rises to the top and the robot arrives at rest there. theta2 moves from its post-impact
   value to theta2* on the paper's quadratic curve r(t) = theta2* + (theta2_td - theta2*)
   (1 - t / T_s)^2 over the transition time T_s, plus a correction
   (theta2dot_td - rdot(0)) t (1 - t / T_s)^3 that matches the post-impact elbow rate (the
   quadratic alone would start with a rate jump the elbow cannot follow; the correction has
   zero value, rate and acceleration at T_s). theta2* is the root, nearest to theta2_td, of the
   energy gap E(T_s; theta2*) - m g rho(theta2*), where E(T_s) is found by integrating the
   zero dynamics of theta2 = r(t) (the stance dynamics of theta1 with theta2 prescribed) over
   the transition; it is a smooth scalar function, solved by bracketing and Brent's method.
   The plan is checked before it is accepted: along the transition lam_z, the friction ratio,
   the torque and the ground clearance of elbow and tip; after it, the CoM must be moving
   towards the top. Otherwise :class:`pinhop.errors.InfeasibleError` (a touchdown with
   momentum about the foot pointing away from the top, such as landing behind the foot while
   still spinning backwards, has no vault).
2. Balance. The separatrix is unstable (the top is a saddle), so once the CoM is within
   ``handover_distance`` of the point above the foot (or the pendulum turns back), a balance
   controller takes over: an LQR on the Jacobian linearisation of the collocated partial
   feedback linearisation (input u = theta2ddot) about x_eq = (theta1_eq(theta2*), theta2*, 0,
   0), which is controllable at any inverted equilibrium (Hauser and Murray). It holds the
   robot at x_eq until phase B starts.

Both stages compute a desired elbow acceleration and pass it to the stance QP
(:class:`pinhop.control.qp.StanceQP`, output theta2) with a friction cone tighter than the physical
one (``friction_margin``) and lam_z >= lam_min, so the simulated contact keeps a margin; where a
bound of the QP was active is logged (``active_log``).

theta_eq is free by default: the touchdown's energy selects theta2*. To end in an equilibrium
chosen elsewhere (phase B's theta_eq), theta2* is imposed and the energy condition is met by the
amplitude of a bump 64 s^3 (1 - s)^3 added to the curve (the free shape), found the same way. A
set-point moved along the manifold of equilibria after the vault does not work: that is not a
motion of the robot (L_O would have to change with the CoM above the foot), and the LQR lets
theta2 lag the set-point by tens of degrees (tried: 69 to 112 deg in 1.5 s). The transition
times T_s in ``DEFAULT_TRANSITION_TIMES`` are tried in order, the first admissible vault wins.

Which touchdowns allow a phase A. The vault needs momentum about the foot towards the top:
landing with the CoM behind the foot, L_O must be clockwise (negative), about -4 kg m^2/s for
the default robot at theta_td = (120, 30) deg. Measured on the default robot (1 kg, 1 m links,
mu = 1): the touchdown of the flight issue's nominal hop (CoM 2.8 m/s at -64 deg, L = +1.73)
has a compressive impulse inside the cone, but leaves L_O = +2.79 kg m^2/s (falling backwards)
and theta2dot = 7.9 rad/s; at that post-impact state no elbow torque keeps lam_z >= 0 and
|lam_x| <= lam_z at once (lam_z >= 0 needs tau <= -2.47 N m, the cone tau >= 0.91 N m), so no
stance controller can hold the contact there: it slips at once. A hop that lands with
L = -3 kg m^2/s and the CoM at 2.5 m/s, 40 deg below the horizontal (L_O = -4.07) vaults to the
paper's theta_eq = (70.5, 112) deg (ours; the paper's (70.2, 248) deg) in about 1.9 s with
|lam_x|/lam_z <= 0.36. A scan of touchdowns at theta_td (theta2dot = 0 before the impact, CoM at
2 to 3 m/s, 30 to 60 deg below the horizontal, L from -5 to +1) found admissible vaults only for
L_O between about -4.5 and -3.3 kg m^2/s and descents of 30 to 50 deg, none at 60 deg.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial

import numpy as np
import pinocchio as pin
from scipy.integrate import solve_ivp
from scipy.linalg import solve_continuous_are
from scipy.optimize import brentq

from pinhop.control.qp.solver import DEFAULT_LAMBDA_MIN_FRACTION, StanceQP
from pinhop.control.qp.terms import QPSolution
from pinhop.errors import ControllerError, InfeasibleError, PlanningError
from pinhop.robot.model import Acrobot

__all__ = [
    "DEFAULT_TRANSITION_TIMES",
    "BalanceController",
    "PhaseAController",
    "PhaseAPlan",
    "Theta2Curve",
    "balance_gain",
    "collocated_rhs",
    "equilibrium_theta1",
    "plan_phase_a",
    "pre_impact_state",
]

_THETA2_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_GRID_STEP = math.radians(10.0)  # bracketing step of the energy-gap roots [rad]
DEFAULT_TRANSITION_TIMES = (0.5, 0.75, 1.0, 1.25, 1.5)
"""Transition times T_s [s] the planner tries, in order."""
_BUMP_GRID = np.linspace(-3.0, 3.0, 25)  # bracketing grid of the bump amplitude [rad]


def _mass_and_bias(robot: Acrobot, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Upper triangle of M(q) (Pinocchio's crba) and h(q, v) of the pinned robot at state x.

    x = (theta1, theta2, theta1dot, theta2dot), the foot at the origin and at rest.
    """
    q = np.array([0.0, 0.0, x[0], x[1]])
    v = np.array([0.0, 0.0, x[2], x[3]])
    return pin.crba(robot.model, robot.data, q), pin.nonLinearEffects(robot.model, robot.data, q, v)


def collocated_rhs(robot: Acrobot, x: np.ndarray, u: float) -> np.ndarray:
    """d/dt (theta1, theta2, theta1dot, theta2dot) in stance with theta2ddot = u imposed: the
    collocated partial feedback linearisation :func:`balance_gain` designs on and phase A's
    vault integrates (theta1ddot from the theta1 row of the pinned stance's M vdot + h)."""
    mass, bias = _mass_and_bias(robot, x)
    return np.array([x[2], x[3], -(mass[2, 3] * u + bias[2]) / mass[2, 2], u])


def _com_offset(robot: Acrobot, theta1: float, theta2: float) -> np.ndarray:
    """CoM relative to the foot (x, z) [m]."""
    return robot.com(np.array([0.0, 0.0, theta1, theta2]))


def equilibrium_theta1(robot: Acrobot, theta2: float) -> float:
    """theta1 [rad] in (0, pi) that puts the CoM straight above the foot for this theta2.

    Args:
        robot: the acrobot.
        theta2: elbow angle [rad].
    """
    offset = _com_offset(robot, math.pi / 2, theta2)
    # turning the whole robot by theta1 - pi/2 turns the CoM offset by the same angle
    return math.pi - math.atan2(offset[1], offset[0])


def pre_impact_state(
    robot: Acrobot,
    theta: tuple[float, float],
    com_velocity: tuple[float, float],
    momentum: float,
    theta2_rate: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A touchdown state: foot at the origin, posture theta, given CoM velocity and L.

    Args:
        robot: the acrobot.
        theta: touchdown posture (theta1, theta2) [rad].
        com_velocity: CoM velocity (xdot, zdot) just before the impact [m/s].
        momentum: angular momentum L about the CoM (eq. (7)) [kg m^2/s].
        theta2_rate: elbow rate just before the impact [rad/s].

    Returns:
        (q, v_minus), the pre-impact configuration and velocity.
    """
    q = np.array([0.0, 0.0, theta[0], theta[1]])
    k1, k2 = robot.K(q)
    rates = np.array([(momentum - k2 * theta2_rate) / k1, theta2_rate])
    foot_velocity = np.asarray(com_velocity, dtype=float) - robot.com_jacobian(q)[:, 2:] @ rates
    return q, np.concatenate([foot_velocity, rates])


def _pivot_distance(robot: Acrobot, theta2: float) -> float:
    """rho(theta2): the foot-CoM distance of the posture theta2 [m]."""
    return float(np.linalg.norm(_com_offset(robot, math.pi / 2, theta2)))


class Theta2Curve:
    """The paper's quadratic from theta2_td to theta2* in T_s, with a rate-matching correction.

    r(t) = theta2* + (theta2_td - theta2*)(1 - s)^2 + (rate_td - rdot_q(0)) t (1 - s)^3
           + bump 64 s^3 (1 - s)^3,
    s = t / T_s, and r = theta2* after T_s. The bump (zero value and rate at both ends, peak
    ``bump`` at s = 1/2) is the free shape when theta2* is imposed (a target posture).

    Args:
        start: theta2 just after the impact [rad].
        rate: theta2dot just after the impact [rad/s].
        end: theta2* [rad].
        duration: T_s [s].
        bump: amplitude of the bump [rad].
    """

    def __init__(
        self, start: float, rate: float, end: float, duration: float, bump: float = 0.0
    ) -> None:
        if not (math.isfinite(duration) and duration > 0):
            raise PlanningError(f"transition duration={duration}, expected a time > 0 [s]")
        self.start, self.rate, self.end, self.duration = start, rate, end, duration
        self.bump = bump
        self._correction = rate + 2.0 * (start - end) / duration

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(r, rdot, rddot) at time t since the impact [rad, rad/s, rad/s^2]."""
        T = self.duration
        if t >= T:
            return (self.end, 0.0, 0.0)
        s = t / T
        d = self.start - self.end
        c = self._correction
        b = 64.0 * self.bump
        value = self.end + d * (1 - s) ** 2 + c * t * (1 - s) ** 3 + b * s**3 * (1 - s) ** 3
        rate = (
            -2 * d * (1 - s) / T
            + c * ((1 - s) ** 3 - 3 * s * (1 - s) ** 2)
            + b * 3 * s**2 * (1 - s) ** 2 * (1 - 2 * s) / T
        )
        accel = (
            2 * d / T**2
            + c * (-6 * (1 - s) ** 2 + 6 * s * (1 - s)) / T
            + b * 6 * s * (1 - s) * (1 - 5 * s + 5 * s**2) / T**2
        )
        return (value, rate, accel)


@dataclass(frozen=True)
class PhaseAPlan:
    """A planned vault from a post-impact state.

    Attributes:
        theta_eq: the equilibrium posture reached (theta1_eq, theta2*) [rad].
        curve: the theta2 reference of the transition (time since the impact).
        transition_time: T_s [s].
        energy_gap: E(T_s) - m g rho(theta2*) of the plan [J] (zero up to the root tolerance).
        min_normal_force: smallest planned lam_z over the transition [N].
        max_friction_ratio: largest planned |lam_x| / lam_z over the transition.
        max_torque: largest planned |tau| over the transition [N m].
        min_clearance: lowest planned elbow or tip height over the transition [m].
    """

    theta_eq: np.ndarray
    curve: Theta2Curve
    transition_time: float
    energy_gap: float
    min_normal_force: float
    max_friction_ratio: float
    max_torque: float
    min_clearance: float


class _Transition:
    """The zero dynamics of theta2 = r(t): theta1 integrated with theta2 prescribed."""

    def __init__(self, robot: Acrobot, theta: np.ndarray, theta_dot: np.ndarray, duration: float):
        self.robot = robot
        self.theta = theta
        self.theta_dot = theta_dot
        self.duration = duration

    def run(self, end: float, bump: float = 0.0, dense: bool = False, rtol: float = 1e-10):
        curve = Theta2Curve(self.theta[1], self.theta_dot[1], end, self.duration, bump)

        def rhs(t: float, y: np.ndarray) -> list[float]:
            r, rdot, rddot = curve(t)
            x = np.array([y[0], r, y[1], rdot])
            return list(collocated_rhs(self.robot, x, rddot)[[0, 2]])

        sol = solve_ivp(
            rhs,
            (0.0, self.duration),
            [self.theta[0], self.theta_dot[0]],
            method="DOP853",
            rtol=rtol,
            atol=0.1 * rtol,
            dense_output=dense,
        )
        return curve, sol

    def energy_gap(self, end: float, bump: float = 0.0, rtol: float = 1e-10) -> float:
        """E(T_s) - m g rho(theta2*) [J]: zero when the vault ends at rest above the foot."""
        _, sol = self.run(end, bump, rtol=rtol)
        theta1, theta1_dot = sol.y[:, -1]
        q = np.array([0.0, 0.0, theta1, end])
        v = np.array([0.0, 0.0, theta1_dot, 0.0])
        top = self.robot.weight * _pivot_distance(self.robot, end)
        return self.robot.energy(q, v) - top


def _roots(fun, grid: np.ndarray) -> list[float]:
    """Roots of fun(x, rtol) bracketed on a grid (at rtol 1e-7), refined by Brent's method."""
    values = [fun(g, rtol=1e-7) for g in grid]
    return [
        brentq(fun, a, b, xtol=1e-13)
        for a, b, fa, fb in zip(grid[:-1], grid[1:], values[:-1], values[1:], strict=True)
        if fa * fb <= 0
    ]


def plan_phase_a(
    robot: Acrobot,
    q: np.ndarray,
    v: np.ndarray,
    transition_times: Sequence[float] = DEFAULT_TRANSITION_TIMES,
    lambda_min: float | None = None,
    mu: float = 1.0,
    friction_margin: float = 0.9,
    theta2_target: float | None = None,
) -> PhaseAPlan:
    """Plan the vault from a post-impact stance state (see the module docstring).

    Without a target the unknown is theta2* (no bump): the roots of the energy gap are tried
    from the nearest to theta2_td on. With ``theta2_target`` (e.g. phase B's theta_eq),
    theta2* is imposed and the unknown is the bump amplitude, tried from the smallest on. Each
    transition time is tried in order; the first admissible vault is returned.

    Args:
        robot: the acrobot.
        q: post-impact configuration (4,), foot on the ground.
        v: post-impact velocity (4,), foot at rest.
        transition_times: candidate T_s, the time theta2 takes to reach theta2* [s].
        lambda_min: lam_z bound [N]; default a fraction of the weight (as the QP).
        mu: friction coefficient; the plan must keep |lam_x| <= friction_margin mu lam_z.
        friction_margin: fraction of the cone the plan (and the QP) may use.
        theta2_target: theta2 of the equilibrium to end in [rad]; default free.

    Raises:
        InfeasibleError: no vault ends at rest above the foot, or every one leaves the contact
            bounds, the torque limit or the ground clearance.
    """
    q = robot.check_q(q)
    v = robot.check_v(v)
    weight = robot.weight
    lam_min = DEFAULT_LAMBDA_MIN_FRACTION * weight if lambda_min is None else lambda_min
    theta, theta_dot = q[2:], v[2:]
    rejected = []
    for duration in transition_times:
        transition = _Transition(robot, theta, theta_dot, duration)
        if theta2_target is None:
            grid = theta[1] + np.arange(-math.pi + _GRID_STEP, math.pi, _GRID_STEP)
            roots = _roots(transition.energy_gap, grid)
            candidates = [(end, 0.0) for end in sorted(roots, key=lambda e: abs(e - theta[1]))]
        else:
            roots = _roots(partial(transition.energy_gap, theta2_target), _BUMP_GRID)
            candidates = [(theta2_target, bump) for bump in sorted(roots, key=abs)]
        if not candidates:
            rejected.append(f"T_s={duration} s: the energy gap has no root")
        for end, bump in candidates:
            plan, problems = _vault(robot, transition, end, bump, lam_min, friction_margin * mu)
            if not problems:
                return plan
            rejected.append(
                f"T_s={duration} s, theta2*={math.degrees(end):.2f} deg, bump={bump:.3f} rad: "
                f"{'; '.join(problems)}"
            )
    raise InfeasibleError(
        f"no admissible vault from theta={np.degrees(theta)} deg, thetadot={theta_dot} rad/s "
        f"(bounds lam_min={lam_min:.3f} N, |lam_x|/lam_z <= {friction_margin} x mu={mu}, "
        f"torque_limit={robot.torque_limit} N m): {' | '.join(rejected)}"
    )


def _vault(
    robot: Acrobot,
    transition: _Transition,
    end: float,
    bump: float,
    lam_min: float,
    max_ratio: float,
) -> tuple[PhaseAPlan, list[str]]:
    """The vault to theta2* = end and the list of the bounds it breaks (empty: admissible)."""
    curve, sol = transition.run(end, bump, dense=True)
    limits = _transition_margins(robot, curve, sol, transition.duration)
    theta1_end, theta1_dot_end = sol.y[:, -1]
    offset = _com_offset(robot, theta1_end, end)
    plan = PhaseAPlan(
        theta_eq=np.array([equilibrium_theta1(robot, end), end]),
        curve=curve,
        transition_time=transition.duration,
        energy_gap=transition.energy_gap(end, bump),
        **limits,
    )
    problems = []
    if offset[0] * theta1_dot_end <= 0:  # x_G and theta1dot of opposite signs: moving away
        problems.append(f"CoM at x={offset[0]:.3f} m moving away from the top")
    if plan.min_normal_force < lam_min:
        problems.append(f"lam_z down to {plan.min_normal_force:.3f} N")
    if plan.max_friction_ratio > max_ratio:
        problems.append(f"|lam_x|/lam_z up to {plan.max_friction_ratio:.3f}")
    if plan.max_torque > robot.torque_limit:
        problems.append(f"|tau| up to {plan.max_torque:.2f} N m")
    if plan.min_clearance < 0:
        problems.append(f"elbow or tip {-plan.min_clearance:.3f} m below the ground")
    return plan, problems


def _transition_margins(robot: Acrobot, curve: Theta2Curve, sol, duration: float) -> dict:
    """Planned contact force, torque and ground clearance sampled along the transition."""
    normal, ratio, torque, clearance = math.inf, 0.0, 0.0, math.inf
    for t in np.linspace(0.0, duration, 201):
        theta1, theta1_dot = sol.sol(t)
        r, rdot, rddot = curve(t)
        x = np.array([theta1, r, theta1_dot, rdot])
        mass, bias = _mass_and_bias(robot, x)
        mass = np.triu(mass) + np.triu(mass, 1).T
        acc = np.array([0.0, 0.0, collocated_rhs(robot, x, rddot)[2], rddot])
        force = mass @ acc + bias  # = (lam_x, lam_z, 0, tau): J^T lam with J = [I 0]
        normal = min(normal, force[1])
        ratio = max(ratio, abs(force[0]) / force[1] if force[1] > 0 else math.inf)
        torque = max(torque, abs(force[3]))
        heights = robot.points(np.array([0.0, 0.0, theta1, r]))[1:, 1]
        clearance = min(clearance, float(heights.min()))
    return {
        "min_normal_force": float(normal),
        "max_friction_ratio": float(ratio),
        "max_torque": float(torque),
        "min_clearance": clearance,
    }


def balance_gain(
    robot: Acrobot,
    theta_eq: np.ndarray,
    state_weights: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0),
    input_weight: float = 1.0,
) -> np.ndarray:
    """LQR gain K (4,) for u = theta2ddot = -K (x - x_eq) about an inverted equilibrium.

    The model is the collocated partial feedback linearisation of the stance dynamics: theta2ddot
    = u imposed, theta1ddot from the first row of (1); its Jacobian linearisation about any
    equilibrium with the CoM above the foot is controllable (Hauser and Murray).

    Args:
        robot: the acrobot.
        theta_eq: equilibrium posture (theta1, theta2) [rad].
        state_weights: LQR weights of (theta1, theta2, theta1dot, theta2dot).
        input_weight: LQR weight of u.
    """
    x_eq = np.array([theta_eq[0], theta_eq[1], 0.0, 0.0])
    step = 1e-6
    columns = []
    for e in np.eye(4):
        plus = collocated_rhs(robot, x_eq + step * e, 0.0)
        minus = collocated_rhs(robot, x_eq - step * e, 0.0)
        columns.append((plus - minus) / (2 * step))
    a = np.column_stack(columns)
    b = (collocated_rhs(robot, x_eq, step) - collocated_rhs(robot, x_eq, -step)) / (2 * step)
    p = solve_continuous_are(a, b[:, None], np.diag(state_weights), np.array([[input_weight]]))
    return (b @ p) / input_weight


class BalanceController:
    """Holds the robot at rest at an inverted equilibrium x_eq = (theta_eq, 0), through the QP.

    Args:
        robot: the acrobot.
        theta_eq: equilibrium posture (theta1, theta2) [rad] (CoM above the foot).
        qp: the stance QP workspace to use (output theta2).
        state_weights: LQR weights of (theta1, theta2, theta1dot, theta2dot).
        input_weight: LQR weight of u = theta2ddot.
    """

    def __init__(
        self,
        robot: Acrobot,
        theta_eq: np.ndarray,
        qp: StanceQP,
        state_weights: tuple[float, float, float, float] = (10.0, 10.0, 1.0, 1.0),
        input_weight: float = 1.0,
    ) -> None:
        self.robot = robot
        self.x_eq = np.array([theta_eq[0], theta_eq[1], 0.0, 0.0])
        self.gain = balance_gain(robot, theta_eq, state_weights, input_weight)
        self.qp = qp

    def solve(self, q: np.ndarray, v: np.ndarray) -> QPSolution:
        """The stance QP tracking theta2ddot = -K (x - x_eq)."""
        x = np.array([q[2], q[3], v[2], v[3]])
        desired = -float(self.gain @ (x - self.x_eq))
        return self.qp.solve(q, v, _THETA2_ROW, 0.0, desired)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] (zero in flight)."""
        return self.solve(q, v).tau if phase == "stance" else 0.0


class PhaseAController:
    """Phase A: the planned vault, then the balance controller (module docstring).

    Plans from the first stance state it sees (or from each touchdown, through ``on_event``).
    Time is measured from that state.

    Args:
        robot: the acrobot.
        mu: friction coefficient of the ground.
        lambda_min: lam_z bound of the QP [N]; default a fraction of the weight.
        friction_margin: the QP's cone is friction_margin * mu.
        transition_times: candidate T_s of the theta2 curve [s] (see :func:`plan_phase_a`).
        handover_distance: |x_G - x_O| below which the balance controller takes over [m].
        tracking_gains: (k1 [1/s^2], k2 [1/s]) of the theta2 tracking during the vault.
        theta2_target: theta2 of the equilibrium to end in (e.g. phase B's theta_eq) [rad];
            default the posture the touchdown's energy selects (:func:`plan_phase_a`).
    """

    def __init__(
        self,
        robot: Acrobot,
        mu: float = 1.0,
        lambda_min: float | None = None,
        friction_margin: float = 0.9,
        transition_times: Sequence[float] = DEFAULT_TRANSITION_TIMES,
        handover_distance: float = 0.03,
        tracking_gains: tuple[float, float] = (400.0, 40.0),
        theta2_target: float | None = None,
    ) -> None:
        if not 0 < friction_margin <= 1:
            raise ControllerError(f"{friction_margin=}, expected a fraction in (0, 1]")
        if not (math.isfinite(handover_distance) and handover_distance > 0):
            raise ControllerError(f"{handover_distance=}, expected a distance > 0 [m]")
        self.robot = robot
        self.mu = mu
        self.friction_margin = friction_margin
        self.transition_times = tuple(transition_times)
        self.handover_distance = handover_distance
        self.tracking_gains = tracking_gains
        self.theta2_target = theta2_target
        self.qp = StanceQP(robot, lambda_min=lambda_min, mu=friction_margin * mu)
        self.lambda_min = self.qp.lambda_min
        self.plan: PhaseAPlan | None = None
        self.balance: BalanceController | None = None
        self.t_start = 0.0
        self.t_handover: float | None = None
        self.active_log: list[tuple[float, tuple[str, ...]]] = []

    def start(self, t: float, q: np.ndarray, v: np.ndarray) -> PhaseAPlan:
        """Plan the vault from the post-impact state (q, v) at time t [s]."""
        self.plan = plan_phase_a(
            self.robot,
            q,
            v,
            transition_times=self.transition_times,
            lambda_min=self.lambda_min,
            mu=self.mu,
            friction_margin=self.friction_margin,
            theta2_target=self.theta2_target,
        )
        self.balance = BalanceController(self.robot, self.plan.theta_eq, self.qp)
        self.t_start = t
        self.t_handover = None
        return self.plan

    def on_event(self, event) -> None:
        """Re-plan at each touchdown from the post-impact state."""
        if event.kind == "touchdown":
            q = event.q.copy()
            q[1] = 0.0
            self.start(event.t, q, event.info["v_plus"])

    @property
    def theta_eq(self) -> np.ndarray:
        """The posture phase A ends in (theta1_eq, theta2*) [rad]."""
        if self.plan is None:
            raise ControllerError("phase A has no plan yet: call start() or simulate it first")
        return self.plan.theta_eq

    def solve(self, t: float, q: np.ndarray, v: np.ndarray) -> QPSolution:
        """The stance QP's answer at (t, q, v): vault tracking, or balance after the handover.

        Plans from (q, v) if there is no plan yet; decides the handover (once) when the CoM is
        within ``handover_distance`` of the point above the foot, or moves away from it, after
        the transition.
        """
        plan = self.start(t, q, v) if self.plan is None else self.plan
        elapsed = t - self.t_start
        if self.t_handover is None and elapsed >= plan.transition_time:
            offset = self.robot.com(q)[0] - q[0]
            rate = self.robot.com_velocity(q, v)[0] - v[0]
            if abs(offset) < self.handover_distance or offset * rate >= 0:
                self.t_handover = t
        if self.t_handover is not None and t >= self.t_handover:
            assert self.balance is not None, "start() builds the balance controller with the plan"
            return self.balance.solve(q, v)
        r, rdot, rddot = plan.curve(elapsed)
        k1, k2 = self.tracking_gains
        desired = rddot - k1 * (q[3] - r) - k2 * (v[3] - rdot)
        return self.qp.solve(q, v, _THETA2_ROW, 0.0, desired)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m]; zero in flight (phase A is a stance controller)."""
        if phase != "stance":
            return 0.0
        solution = self.solve(t, q, v)
        if solution.active:
            self.active_log.append((t, solution.active))
        return solution.tau
