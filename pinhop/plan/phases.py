"""One phase of the cycle on a Hermite-Simpson mesh: its dynamics, path constraints and cost.

A phase (phase B or phase A in stance, or the flight) of duration T on N intervals has the
state x = (theta1, theta2, theta1dot, theta2dot) and the elbow torque u at the 2N + 1 knots and
midpoints (separated Hermite-Simpson collocation): on each interval of length h = T w_k (the
fixed fractions w_k of :meth:`PlanSettings.interval_fractions`, graded where the motion is
fastest),

    x_m = (x_0 + x_1) / 2 + h (f_0 - f_1) / 8,     x_1 - x_0 = h (f_0 + 4 f_m + f_1) / 6,

with f = (theta_dot, theta_ddot) the stance dynamics (6) (foot pinned) or the flight dynamics
(4); the state between points is the cubic Hermite interpolant and the torque the quadratic
through (u_0, u_m, u_1) (:mod:`pinhop.plan.gait_plan` evaluates both). In flight only (theta,
theta_dot) are collocated: the CoM moves on its exact parabola (section 2.4), which keeps the
optimiser from exploiting the discretisation error of a collocated free-body translation.

Path constraints at every knot and midpoint, in stance: lam_z >= lam_min, |lam_x| <= c mu lam_z
(c: the planning margin), elbow and tip above the clearance; in flight: the foot above the
ground before the touchdown, elbow and tip above the clearance; in both |u| <= the torque
budget, |theta2dot| <= the URDF's speed limit, and the torque changes between neighbouring
points no faster than the actuator's rate bound (which keeps the torque interpolant, and with
it lam between the points, from swinging where the constraints are not checked).

Between those points a plan can still break its constraints (issue 25: |lam_x| 0.67 N over the
cone, a point of the robot 0.4 mm under the ground). So a phase can also be built with
:data:`EXTRA_POINTS` constraint points in each interval, each an NLP parameter pair: its place
r in the interval (``R_<phase>``, a fraction of the interval) and whether it holds
(``ON_<phase>``, 1 or 0; off by default, its constraints then relaxed by :data:`OFF`). The
dense check (:mod:`pinhop.plan.dense`) turns points on where the interpolant breaks a
constraint, at the place it breaks it most, and the plan is re-solved warm started on that
problem (built once per robot and settings, at the first plan that needs it: a plan that passes
is solved on exactly the problem without them, whose solves cost half as much).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from pinhop.plan.nlp import NLP
from pinhop.robot.symbolic import SymbolicAcrobot

__all__ = [
    "EXTRA_POINTS",
    "OFF",
    "QUARTERS",
    "ExtraPoints",
    "Phase",
    "PhaseFunctions",
    "collocate",
    "hold_where_on",
    "stance_path_constraints",
]

_WORK_SMOOTHING = 0.1  # [W] eps of sqrt(p^2 + eps^2), the smoothed |tau theta2dot|
QUARTERS = (0.25, 0.75)
"""Fractions of each interval where the path constraints also hold on the interpolant."""
EXTRA_POINTS = 3
"""Constraint points per interval that the dense check may turn on (module docstring): an
interval may break its constraints at two places (lam near the release, the clearance of a
swinging link), and a re-solve may move the worst place of one away from its point; when all
are on, the nearest moves (:meth:`pinhop.plan.dense.Placement.place`). Each point costs every
solve of the problem with them: 3 per interval make the nominal warm solve 0.31 -> 0.69 s."""
OFF = 1e3
"""By how much an off point's constraints are relaxed, in each group's units (N, m, N m,
rad/s): far beyond any margin, so that an off point never binds."""


def _hermite(x0: ca.SX, f0: ca.SX, x1: ca.SX, f1: ca.SX, h: ca.SX, r: float | ca.SX) -> ca.SX:
    """The cubic Hermite interpolant through (x0, f0) and (x1, f1) at fraction r of h."""
    h00, h10 = 2 * r**3 - 3 * r**2 + 1, r**3 - 2 * r**2 + r
    h01, h11 = -2 * r**3 + 3 * r**2, r**3 - r**2
    return h00 * x0 + h10 * h * f0 + h01 * x1 + h11 * h * f1


def _quadratic(u0: ca.SX, um: ca.SX, u1: ca.SX, r: float | ca.SX) -> ca.SX:
    """The quadratic through (u0, um, u1) at fraction r of the interval."""
    return u0 * (1 - r) * (1 - 2 * r) + 4 * um * r * (1 - r) + u1 * r * (2 * r - 1)


class PhaseFunctions:
    """The CasADi functions every phase of the cycle is assembled from (built once per robot).

    Attributes:
        defect: {"stance", "flight"} -> (x0, xm, x1, u0, um, u1, h) -> (defects (8,),
            (effort, work) quadratures of the interval, the interpolated states (4, 2) and
            torques (1, 2) at the QUARTERS of the interval).
        interpolant: {"stance", "flight"} -> (x0, x1, u0, um, u1, h, r) -> the interpolated
            states (4, E) and torques (1, E) at the fractions r (E,) of the interval,
            E = :data:`EXTRA_POINTS`.
        stance_path: (x, u, mu_c) -> (lam_z, lam_x - mu_c lam_z, -lam_x - mu_c lam_z, z_elbow,
            z_tip) with the foot pinned at height 0.
        flight_path: (x, t, c0, vc0) -> (z_foot, z_elbow, z_tip) with the CoM on the parabola
            c0 + vc0 t - g t^2 / 2 (relative to the lift-off foot).
    """

    def __init__(self, model: SymbolicAcrobot) -> None:
        self.model = model
        x = ca.SX.sym("x", 4)
        u = ca.SX.sym("u")
        h = ca.SX.sym("h")
        points = {name: ca.SX.sym(name, 4) for name in ("x0", "xm", "x1")}
        torques = {name: ca.SX.sym(name) for name in ("u0", "um", "u1")}
        self.defect = {}
        self.interpolant = {}
        for kind in ("stance", "flight"):

            def f(xk: ca.SX, uk: ca.SX, kind: str = kind) -> ca.SX:
                th, dth = xk[:2], xk[2:]
                acc = (
                    model.stance(th, dth, uk)[0] if kind == "stance" else model.flight(th, dth, uk)
                )
                return ca.vertcat(dth, acc)

            (x0, xm, x1), (u0, um, u1) = points.values(), torques.values()
            f0, fm, f1 = f(x0, u0), f(xm, um), f(x1, u1)
            defects = ca.vertcat(
                xm - (x0 + x1) / 2 - h * (f0 - f1) / 8, x1 - x0 - h * (f0 + 4 * fm + f1) / 6
            )

            def work(xk: ca.SX, uk: ca.SX) -> ca.SX:
                return ca.sqrt((uk * xk[3]) ** 2 + _WORK_SMOOTHING**2)

            effort = h * (u0**2 + 4 * um**2 + u1**2) / 6
            energy = h * (work(x0, u0) + 4 * work(xm, um) + work(x1, u1)) / 6
            # the interpolant at s = 1/4 and 3/4 of the interval (cubic Hermite state through
            # x0, f0, x1, f1; quadratic torque through u0, um, u1), where the path
            # constraints are enforced too
            quarters_x = [_hermite(x0, f0, x1, f1, h, r) for r in QUARTERS]
            quarters_u = [_quadratic(u0, um, u1, r) for r in QUARTERS]
            self.defect[kind] = ca.Function(
                f"defect_{kind}",
                [x0, xm, x1, u0, um, u1, h],
                [
                    defects,
                    ca.vertcat(effort, energy),
                    ca.horzcat(*quarters_x),
                    ca.horzcat(*quarters_u),
                ],
            )
            r = ca.SX.sym("r", EXTRA_POINTS)
            self.interpolant[kind] = ca.Function(
                f"interpolant_{kind}",
                [x0, x1, u0, um, u1, h, r],
                [
                    ca.horzcat(*[_hermite(x0, f0, x1, f1, h, r[j]) for j in range(EXTRA_POINTS)]),
                    ca.horzcat(*[_quadratic(u0, um, u1, r[j]) for j in range(EXTRA_POINTS)]),
                ],
            )
        mu_c = ca.SX.sym("mu_c")
        lam = model.stance(x[:2], x[2:], u)[1]
        pts = model.points(x[:2])
        self.stance_path = ca.Function(
            "stance_path",
            [x, u, mu_c],
            [ca.vertcat(lam[1], lam[0] - mu_c * lam[1], -lam[0] - mu_c * lam[1], pts[1], pts[3])],
        )
        t = ca.SX.sym("t")
        c0, vc0 = ca.SX.sym("c0", 2), ca.SX.sym("vc0", 2)
        com = c0 + vc0 * t + ca.vertcat(0, -model.g * t**2 / 2)
        z_foot = com[1] - model.com_offset(x[:2])[1]
        self.flight_path = ca.Function(
            "flight_path", [x, t, c0, vc0], [ca.vertcat(z_foot, z_foot + pts[1], z_foot + pts[3])]
        )


@dataclass
class ExtraPoints:
    """A phase's extra constraint points (module docstring), E per interval, interval by
    interval.

    Attributes:
        X: the interpolated states there, 4 x EN.
        U: the interpolated torques there, 1 x EN.
        fractions: their places as fractions of the phase, 1 x EN.
        on: 1 where a point holds, 0 where it is off (parameters), 1 x EN.
    """

    X: ca.SX
    U: ca.SX
    fractions: ca.SX
    on: ca.SX


@dataclass
class Phase:
    """The decision variables of one phase.

    Attributes:
        name: "B", "F" or "A".
        kind: "stance" or "flight".
        X: states at knots and midpoints, 4 x (2N + 1).
        U: torques at knots and midpoints, 1 x (2N + 1).
        Xq: the interpolated states at the QUARTERS of each interval, 4 x 2N.
        Uq: the interpolated torques there, 1 x 2N.
        extra: its extra constraint points, or None in a phase built without them.
        T: duration [s].
        intervals: N.
        fractions: the intervals' widths as fractions of T (N,).
        effort: int u^2 dt by Simpson's rule; work: int |u theta2dot| dt (smoothed).
    """

    name: str
    kind: str
    X: ca.SX
    U: ca.SX
    T: ca.SX
    Xq: ca.SX
    Uq: ca.SX
    intervals: int
    fractions: np.ndarray
    effort: ca.SX
    work: ca.SX
    extra: ExtraPoints | None


def collocate(
    nlp: NLP,
    functions: PhaseFunctions,
    name: str,
    kind: str,
    fractions: np.ndarray,
    duration: tuple[float, float],
    torque_bound: ca.SX,
    speed_limit: float,
    torque_rate: float,
    extra_points: bool = False,
) -> Phase:
    """Declare one phase's variables and its collocation defects, torque, torque-rate and
    speed bounds; ``fractions`` are the intervals' widths as fractions of the duration. With
    ``extra_points``, each interval carries :data:`EXTRA_POINTS` constraint points, the
    parameters ``R_<name>`` and ``ON_<name>`` (E x N, module docstring), off by default."""
    intervals = len(fractions)
    n = 2 * intervals + 1
    X = nlp.variable(f"X_{name}", (4, n), -np.inf, np.inf)
    U = nlp.variable(f"U_{name}", (1, n), -np.inf, np.inf)
    T = nlp.variable(f"T_{name}", (1, 1), 0.0, np.inf, float(np.mean(duration)))
    nlp.constraint("duration", T, duration[0], duration[1])
    nlp.constraint("torque", ca.vertcat(U - torque_bound, -U - torque_bound), -np.inf, 0.0)
    nlp.constraint("speed_limit", X[3, :], -speed_limit, speed_limit)
    step = T * ca.DM(fractions).T
    # explicit indices: CasADi's X[:, 0:-1:2] on a one-row matrix returns its first element
    starts, middles, ends = (list(range(k, n, 2)) for k in (0, 1, 2))
    starts = starts[:-1]
    defects, costs, quarter_x, quarter_u = functions.defect[kind].map(intervals)(
        X[:, starts], X[:, middles], X[:, ends], U[:, starts], U[:, middles], U[:, ends], step
    )
    nlp.constraint("dynamics", defects, 0.0, 0.0)
    nlp.constraint(
        "torque", ca.vertcat(quarter_u - torque_bound, -quarter_u - torque_bound), -np.inf, 0.0
    )
    nlp.constraint("speed_limit", quarter_x[3, :], -speed_limit, speed_limit)
    extra = (
        _extra_points(nlp, functions, name, kind, fractions, X, U, step) if extra_points else None
    )
    if extra is not None:
        bound, speed, u, rate = torque_bound, speed_limit, extra.U, extra.X[3, :]
        hold_where_on(nlp, "torque", ca.vertcat(bound - u, bound + u), extra.on)
        hold_where_on(nlp, "speed_limit", ca.vertcat(speed - rate, speed + rate), extra.on)
    halves = ca.DM(np.repeat(fractions, 2) / 2).T
    change = (U[:, 1:] - U[:, :-1]) / (T * halves)
    nlp.constraint("torque", change, -torque_rate, torque_rate)
    effort, work = ca.sum2(costs[0, :]), ca.sum2(costs[1, :])
    return Phase(
        name, kind, X, U, T, quarter_x, quarter_u, intervals, fractions, effort, work, extra
    )


def _extra_points(
    nlp: NLP,
    functions: PhaseFunctions,
    name: str,
    kind: str,
    fractions: np.ndarray,
    X: ca.SX,
    U: ca.SX,
    step: ca.SX,
) -> ExtraPoints:
    """The phase's extra points: the parameters ``R_<name>`` (places) and ``ON_<name>``
    (E x N) and the interpolant there."""
    intervals = len(fractions)
    count = EXTRA_POINTS * intervals
    places = nlp.parameter(f"R_{name}", (EXTRA_POINTS, intervals), 0.5)
    on = ca.reshape(nlp.parameter(f"ON_{name}", (EXTRA_POINTS, intervals), 0.0), 1, count)
    n = 2 * intervals + 1
    starts, middles, ends = (list(range(k, n, 2)) for k in (0, 1, 2))
    x, u = functions.interpolant[kind].map(intervals)(
        X[:, starts[:-1]], X[:, ends], U[:, starts[:-1]], U[:, middles], U[:, ends], step, places
    )
    edges = np.concatenate([[0.0], np.cumsum(fractions)])[:-1]
    where = ca.DM(np.repeat(edges, EXTRA_POINTS)).T + ca.DM(
        np.repeat(fractions, EXTRA_POINTS)
    ).T * ca.reshape(places, 1, count)
    return ExtraPoints(x, u, where, on)


def hold_where_on(nlp: NLP, group: str, margins: ca.SX, on: ca.SX) -> None:
    """margins >= 0 at the extra points that are on (``on`` 1 x n, ``margins`` k x n); an off
    point's margins are relaxed by :data:`OFF`."""
    nlp.constraint(group, margins + OFF * (1 - ca.repmat(on, margins.shape[0], 1)), 0.0, np.inf)


def stance_path_constraints(
    nlp: NLP,
    functions: PhaseFunctions,
    phase: Phase,
    mu_c: ca.SX,
    lambda_min: ca.SX,
    clearance: float,
) -> None:
    """lam_z >= lam_min, the cone |lam_x| <= mu_c lam_z and the clearance at every point
    (knots, midpoints, the quarters of the interpolant and the extra points that are on)."""
    X, U = ca.horzcat(phase.X, phase.Xq), ca.horzcat(phase.U, phase.Uq)
    rows = functions.stance_path.map(X.shape[1])(X, U, mu_c)
    nlp.constraint("normal_force", rows[0, :] - lambda_min, 0.0, np.inf)
    nlp.constraint("friction", rows[1:3, :], -np.inf, 0.0)
    nlp.constraint("clearance", rows[3:5, :], clearance, np.inf)
    extra = phase.extra
    if extra is None:
        return
    rows = functions.stance_path.map(extra.on.shape[1])(extra.X, extra.U, mu_c)
    hold_where_on(nlp, "normal_force", rows[0, :] - lambda_min, extra.on)
    hold_where_on(nlp, "friction", -rows[1:3, :], extra.on)
    hold_where_on(nlp, "clearance", rows[3:5, :] - clearance, extra.on)
