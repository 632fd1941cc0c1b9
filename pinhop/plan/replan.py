"""Re-planning from the state the plant actually reached: phase A from the post-impact state
(section 5's phase A), and the flight with phase A from the lift-off state (section 4).

Phase A ends at rest at the unstable equilibrium x_eq, and its approach is sensitive: a small
error of the post-impact state costs large corrections along the nominal path (the
finite-horizon LQR's cost-to-go of a 0.01 rad error in theta1 at the start of the nominal phase
A is about 3.5 times that of the balance at x_eq). So at a touchdown off the plan (by more than
:data:`pinhop.gait.REPLAN_THRESHOLD`) the controller re-plans phase A alone, from the measured
post-impact state to rest at the plan's theta_eq under tau_hold, with the cycle's stance
constraints (lam_z >= lam_min, the cone, clearance, torque and speed bounds) and a free
duration that ends before the cycle's planned end (the rest absorbs the difference, so the
cycle keeps its time), warm started from the nominal phase A; the tracking then starts on its
path. One NLP is built per robot and settings and kept.

A lift-off off the plan (a plant that is not the model launches with another CoM velocity and
angular momentum) is answered earlier, by :class:`FlightReplanner`: the rest of the flight and
phase A are re-planned together from the measured lift-off state (the CoM on its exact
parabola from the measured CoM position and velocity, L conserved, eq. (7)), through the
touchdown impact, to rest at theta_eq, with the cycle's flight and stance constraints. The
nominal touchdown posture alone is not enough then: with another L the same posture leaves
another post-impact rate (on the m2 + 5 % plant, +0.53 rad/s in theta1dot, from which no phase A
exists). The re-plan keeps the planned posture as a penalty (:data:`POSTURE_WEIGHT`), gives it
up as far as a phase A to rest needs, and leaves the landing spot (the step) free.

A push in phase B (issue 11) leaves phase B's TVLQR a theta1 error it lets grow (0.008 ->
0.117 rad by the release on a 0.41 N s push), and the plan's torque step at the release then
slips the foot or does not release it. :class:`PhaseBReplanner` re-plans the rest of phase B
from the measured stance state to the plan's release state, with the stance constraints and a
remaining time free within bounds: the plan's torque step then releases as planned (the
release conditions hold on the plan's lift-off state and flight torque) and the flight and
phase A stay the plan's. Where that does not exist (a push late in phase B, or one that slowed
theta1 too much), :class:`TailReplanner` re-plans the tail of the cycle: the rest of phase B,
the torque release (both conditions of :func:`pinhop.plan.junctions.torque_release`) at a free
lift-off state, the flight to the touchdown at the command's step near the planned posture
(within :data:`_TRUST`, the posture penalised as in the flight re-plan), and phase A to rest.
On the campaign's first 40 phase-B pushes the first converged in 15-57 iterations, the tail in
27-62 (0.2-6 s here, on a shared machine).
"""

from __future__ import annotations

import json
from dataclasses import replace

import casadi as ca
import numpy as np

from pinhop.model import Acrobot
from pinhop.plan.command import PlanSettings
from pinhop.plan.cycle import command_parameters
from pinhop.plan.dense import Launch, refine
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.junctions import (
    flight_path_constraints,
    flight_start,
    torque_release,
    touchdown,
)
from pinhop.plan.margins import Limits
from pinhop.plan.nlp import NLP, Solution
from pinhop.plan.phases import Phase, PhaseFunctions, collocate, stance_path_constraints
from pinhop.plan.solve import phase_functions, urdf_sha

__all__ = [
    "B_ITERATIONS",
    "LEAST_LEFT",
    "POSTURE_WEIGHT",
    "REPLAN_ITERATIONS",
    "TAIL_ITERATIONS",
    "FlightReplanner",
    "PhaseAReplanner",
    "PhaseBReplanner",
    "TailReplanner",
]

_problems: dict[str, NLP] = {}
LEAST_LEFT = 0.05
"""[s] the shortest rest of a phase a re-plan warm-starts from or plans (phase B's)."""
_FLIGHT_LEFT = (LEAST_LEFT, 1.2)  # [s] bounds of the re-planned flight's duration
REPLAN_ITERATIONS = 500
"""IPOPT's iteration cap of a re-plan: warm-started re-plans that converged took 14-29
iterations (one phase A after a 2 cm step down, 294); those that did not ran to the planner's
cap (3000, about 20 s each here), which then made most of a failing campaign trial's time."""
B_ITERATIONS = 100
"""IPOPT's iteration cap of a phase B re-plan to the plan's release state: on 20 seeded
pushes those that converged took 16-45 iterations; those that did not (the push too late or
too large for the plan's lift-off) ran to 500 in up to 24 s, before the tail re-plan
(:class:`TailReplanner`) that answers them."""
TAIL_ITERATIONS = 150
"""IPOPT's iteration cap of a tail re-plan (:class:`TailReplanner`): those that converged
took 28-62 iterations; those that did not ran to 500 in 30-100 s here."""
POSTURE_WEIGHT = 1e4
"""Weight of the landing posture's distance from the plan's in a flight re-plan [N^2 m^2 s /
rad^2]: 1 deg costs 3 (the nominal cycle's effort is 289). At 1e5 the m2 + 5 % plant landed
within 0.5 deg and slipped in phase A; at 1e4 it lands within 0.27 deg and keeps its checks."""
_TRUST = np.radians(2.0)
"""A flight re-plan lands within this of the tracked plan's touchdown posture [rad]: it
corrects the landing rather than choosing another of the cycle's local optima (from a state
near the reference IPOPT otherwise converged to a landing 60 deg away in theta2)."""


def _stance(
    nlp: NLP,
    robot: Acrobot,
    plan: GaitPlan,
    functions: PhaseFunctions,
    name: str,
    p: dict[str, ca.SX],
    duration: tuple[float, float],
    extra_points: bool,
) -> Phase:
    """Stance phase ``name`` on the plan's mesh, lasting within ``duration`` [s], with the
    cycle's stance constraints (lam_z >= lam_min, the cone at the planning margin, clearance,
    torque and speed bounds; ``p``'s mu_c, lambda_min and torque_bound), and with the dense
    check's extra points if asked."""
    settings = plan.settings
    phase = collocate(
        nlp,
        functions,
        name,
        "stance",
        settings.interval_fractions(name),
        duration,
        p["torque_bound"],
        robot.velocity_limit,
        settings.torque_rate,
        extra_points,
    )
    stance_path_constraints(nlp, functions, phase, p["mu_c"], p["lambda_min"], settings.clearance)
    return phase


def _phase_a(
    nlp: NLP, robot: Acrobot, plan: GaitPlan, functions: PhaseFunctions, extra_points: bool
) -> tuple[Phase, dict[str, ca.SX]]:
    """Phase A to rest at theta_eq under tau_hold, with the stance constraints and a duration
    of at most ``latest_end``; returns it and the parameters it declared."""
    p = {
        name: nlp.parameter(name, (2, 1) if name == "theta_eq" else (1, 1))
        for name in ("theta_eq", "tau_hold", "mu_c", "lambda_min", "torque_bound", "latest_end")
    }
    phase = _stance(nlp, robot, plan, functions, "A", p, plan.settings.durations["A"], extra_points)
    nlp.constraint("duration", phase.T - p["latest_end"], -np.inf, 0.0)
    rest = ca.vertcat(p["theta_eq"], 0.0, 0.0)
    nlp.constraint("dynamics", phase.X[:, -1] - rest, 0.0, 0.0)
    nlp.constraint("dynamics", phase.U[0, -1] - p["tau_hold"], 0.0, 0.0)
    return phase, p


def _build(robot: Acrobot, plan: GaitPlan, functions: PhaseFunctions, extra_points: bool) -> NLP:
    """Phase A from ``x_start`` to rest."""
    nlp = NLP()
    start = nlp.parameter("x_start", (4, 1))
    phase, _ = _phase_a(nlp, robot, plan, functions, extra_points)
    nlp.constraint("dynamics", phase.X[:, 0] - start, 0.0, 0.0)
    nlp.minimize(phase.effort)
    return nlp


def _flight(
    nlp: NLP,
    robot: Acrobot,
    plan: GaitPlan,
    functions: PhaseFunctions,
    p: dict[str, ca.SX],
    extra_points: bool,
) -> Phase:
    """The (rest of the) flight on the plan's mesh, lasting within :data:`_FLIGHT_LEFT`."""
    settings = plan.settings
    return collocate(
        nlp,
        functions,
        "F",
        "flight",
        settings.interval_fractions("F"),
        _FLIGHT_LEFT,
        p["torque_bound"],
        robot.velocity_limit,
        settings.torque_rate,
        extra_points,
    )


def _near_landing(nlp: NLP, f: Phase) -> None:
    """The landing posture within :data:`_TRUST` of ``theta_td_near``."""
    near = nlp.parameter("theta_td_near", (2, 1))
    nlp.constraint("posture", f.X[:2, -1] - near, -_TRUST, _TRUST)


def _landing(
    nlp: NLP,
    plan: GaitPlan,
    functions: PhaseFunctions,
    f: Phase,
    a: Phase,
    p: dict[str, ca.SX],
    c0: ca.SX,
    vc0: ca.SX,
    elapsed: ca.SX | float,
    step: float | None,
) -> ca.SX:
    """The flight ``f`` (the CoM at ``c0`` moving at ``vc0`` at its start, relative to the
    take-off foot; ``elapsed`` [s] of it flown before) to the touchdown at ``step`` (None: a
    free landing spot), the impact, and phase A ``a`` from the post-impact state; returns the
    flight's and phase A's share of the cycle's cost, with the planned landing posture
    ``theta_td_plan`` as a penalty (:data:`POSTURE_WEIGHT`)."""
    settings = plan.settings
    flight_path_constraints(
        nlp, functions, f, c0, vc0, settings.clearance, settings.swing_height, elapsed
    )
    spot = (
        nlp.variable("step", (1, 1), -np.inf, np.inf, plan.command.step)
        if step is None
        else ca.SX(step)
    )
    dth_plus, _ = touchdown(nlp, functions.model, f, c0, vc0, spot, p["mu_c"], settings)
    nlp.constraint("dynamics", a.X[:, 0] - ca.vertcat(f.X[:2, -1], dth_plus), 0.0, 0.0)
    # section 4's purpose, landing in the plan's posture, as a penalty: kept where a phase A
    # from there exists, given up only as far as one needs
    planned = nlp.parameter("theta_td_plan", (2, 1))
    landing = POSTURE_WEIGHT * ca.sumsqr(f.X[:2, -1] - planned)
    # the cycle's cost with the cycle time kept: the rest lasts what the flight and phase A
    # leave, at hold^2 per second (pinhop.plan.cycle)
    return f.effort + a.effort - p["tau_hold"] ** 2 * (f.T + a.T) + landing


def _build_flight(
    robot: Acrobot, plan: GaitPlan, functions: PhaseFunctions, extra_points: bool
) -> NLP:
    """The rest of the flight from (theta, theta_dot) = ``x_start`` with the CoM at ``c0``
    moving at ``vc0`` (relative to the take-off foot), the impact, and phase A to rest."""
    nlp = NLP()
    start = nlp.parameter("x_start", (4, 1))
    c0, vc0 = nlp.parameter("c0", (2, 1)), nlp.parameter("vc0", (2, 1))
    a, p = _phase_a(nlp, robot, plan, functions, extra_points)
    f = _flight(nlp, robot, plan, functions, p, extra_points)
    nlp.constraint("dynamics", f.X[:, 0] - start, 0.0, 0.0)
    _near_landing(nlp, f)
    # in flight the torque continues (it may jump at the lift-off and the touchdown only)
    elapsed = nlp.parameter("since_liftoff")
    torque, continuous = nlp.parameter("torque_now"), nlp.parameter("torque_continuous")
    nlp.constraint("dynamics", continuous * (f.U[0, 0] - torque), 0.0, 0.0)
    nlp.minimize(_landing(nlp, plan, functions, f, a, p, c0, vc0, elapsed, None))
    return nlp


def _rest_of_b(
    nlp: NLP,
    robot: Acrobot,
    plan: GaitPlan,
    functions: PhaseFunctions,
    p: dict[str, ca.SX],
    extra_points: bool,
) -> Phase:
    """The rest of phase B from ``x_start``, lasting from ``shortest`` to ``longest`` [s]."""
    start = nlp.parameter("x_start", (4, 1))
    p.update({name: nlp.parameter(name) for name in ("shortest", "longest")})
    longest = plan.settings.durations["B"][1]
    b = _stance(nlp, robot, plan, functions, "B", p, (LEAST_LEFT, longest), extra_points)
    nlp.constraint("duration", ca.vertcat(b.T - p["shortest"], p["longest"] - b.T), 0.0, np.inf)
    nlp.constraint("dynamics", b.X[:, 0] - start, 0.0, 0.0)
    return b


def _build_tail(
    robot: Acrobot, plan: GaitPlan, functions: PhaseFunctions, extra_points: bool
) -> NLP:
    """The rest of phase B from ``x_start``, the torque release (its two conditions) at a free
    lift-off state, the flight to the touchdown at the command's step near the planned
    posture, the impact, and phase A to rest: the cycle's tail from a pushed stance."""
    nlp = NLP()
    a, p = _phase_a(nlp, robot, plan, functions, extra_points)
    b = _rest_of_b(nlp, robot, plan, functions, p, extra_points)
    f = _flight(nlp, robot, plan, functions, p, extra_points)
    x_lo = b.X[:, -1]
    torque_release(nlp, functions.model, x_lo, f.U[0, 0], plan.settings)
    nlp.constraint("dynamics", f.X[:, 0] - x_lo, 0.0, 0.0)
    _near_landing(nlp, f)
    c0, vc0 = flight_start(functions.model, x_lo)
    tail = _landing(nlp, plan, functions, f, a, p, c0, vc0, 0.0, plan.command.step)
    nlp.minimize(b.effort - p["tau_hold"] ** 2 * b.T + tail)
    return nlp


def _build_b(robot: Acrobot, plan: GaitPlan, functions: PhaseFunctions, extra_points: bool) -> NLP:
    """The rest of phase B from ``x_start`` to the plan's release state ``x_liftoff``, lasting
    from ``shortest`` to ``longest`` [s]: the plan's torque step at its end releases as
    planned (:func:`pinhop.plan.junctions.torque_release` holds on the plan's lift-off)."""
    nlp = NLP()
    p = {name: nlp.parameter(name) for name in ("mu_c", "lambda_min", "torque_bound")}
    b = _rest_of_b(nlp, robot, plan, functions, p, extra_points)
    nlp.constraint("dynamics", b.X[:, -1] - nlp.parameter("x_liftoff", (4, 1)), 0.0, 0.0)
    nlp.minimize(b.effort)
    return nlp


def _parameters(robot: Acrobot, plan: GaitPlan) -> dict[str, object]:
    cycle = command_parameters(robot, plan.command, plan.settings)
    return {
        "theta_eq": plan.theta_eq.reshape(2, 1),
        "tau_hold": plan.tau_hold,
        "mu_c": cycle["mu_c"],
        "lambda_min": cycle["lambda_min"],
        "torque_bound": cycle["torque_bound"],
    }


def _problem(robot: Acrobot, plan: GaitPlan, kind: str, extra_points: bool = False) -> NLP:
    """The re-planning NLP of ``kind`` ("A", "F", "B" or "tail"), built once per robot and
    settings (with the dense check's extra points: at the first re-plan that needs them)."""
    key = json.dumps([kind, urdf_sha(robot), plan.settings.key(), extra_points], sort_keys=True)
    if key not in _problems:
        build = {"A": _build, "F": _build_flight, "B": _build_b, "tail": _build_tail}[kind]
        _problems[key] = build(robot, plan, phase_functions(robot), extra_points)
    return _problems[key]


def _with_phases(plan: GaitPlan, values: dict[str, np.ndarray], names: tuple[str, ...]) -> GaitPlan:
    """``plan`` with the phases ``names`` replaced by a solution's."""
    return replace(
        plan,
        durations={**plan.durations, **{n: float(values[f"T_{n}"][0, 0]) for n in names}},
        knots={**plan.knots, **{n: values[f"X_{n}"].copy() for n in names}},
        torques={**plan.torques, **{n: values[f"U_{n}"].ravel().copy() for n in names}},
        _splines={},
    )


def _remaining(robot: Acrobot, plan: GaitPlan, name: str, elapsed: float) -> dict[str, np.ndarray]:
    """The warm start of a re-plan: ``plan``'s phase ``name`` after ``elapsed`` [s] on the
    phase's mesh (knots and midpoints; the plan's own at ``elapsed`` = 0)."""
    if elapsed == 0.0:
        return {
            f"X_{name}": plan.knots[name],
            f"U_{name}": plan.torques[name].reshape(1, -1),
            f"T_{name}": np.array([[plan.durations[name]]]),
        }
    left = max(plan.durations[name] - elapsed, LEAST_LEFT)
    edges = np.concatenate([[0.0], np.cumsum(plan.settings.interval_fractions(name))])
    middles = (edges[:-1] + edges[1:]) / 2
    points = np.concatenate([np.column_stack([edges[:-1], middles]).ravel(), [1.0]])
    times = elapsed + left * points
    return {
        f"X_{name}": plan.state(robot, name, times).T,
        f"U_{name}": np.asarray(plan.torque(name, times), dtype=float).reshape(1, -1),
        f"T_{name}": np.array([[left]]),
    }


class _Replanner:
    """What every re-planner shares: its NLP of kind ``_KIND`` (built once per robot and
    settings), the bounds its phases are planned within (:attr:`limits`), and a solve refined
    until the re-planned phases ``_NAMES`` pass their dense check
    (:func:`pinhop.plan.dense.refine`): a re-plan that cannot be made to pass is refused
    (None), as one that does not converge.

    Args:
        robot: the controller's model robot.
        plan: the gait plan.
        margins: the settings whose margins the re-plan keeps (default the plan's); its
            clearance is built into the NLP, the normal-force and friction margins are
            parameters.
    """

    _KIND = ""
    _NAMES: tuple[str, ...] = ()

    def __init__(self, robot: Acrobot, plan: GaitPlan, margins: PlanSettings | None = None) -> None:
        self.robot, self.plan = robot, plan
        margins = margins or plan.settings
        self._built = replace(plan, settings=replace(plan.settings, clearance=margins.clearance))
        self._nlp = _problem(robot, self._built, self._KIND)
        self._parameters = _parameters(robot, replace(plan, settings=margins))
        self.limits = Limits.of(robot, plan.command, margins)
        self.last: Solution | None = None

    def _solve(
        self,
        parameters: dict[str, object],
        guess: dict[str, np.ndarray],
        cap: int,
        base: GaitPlan,
        launch: Launch | None = None,
    ) -> GaitPlan | None:
        """``base`` with the phases ``_NAMES`` solved from ``guess`` (at most ``cap``
        iterations per solve) and refined, or None (:attr:`last` holds the last solve)."""
        tolerance = self.plan.settings.tolerance
        self.last = self._nlp.solve(parameters, guess, tolerance, cap)
        if not self.last.success:
            return None
        values = self.last.values

        def resolve(points: dict[str, np.ndarray]) -> GaitPlan | None:
            nonlocal values
            nlp = _problem(self.robot, self._built, self._KIND, extra_points=True)
            self.last = nlp.solve({**parameters, **points}, values, tolerance, cap)
            if not self.last.success:
                return None
            values = self.last.values
            return _with_phases(base, values, self._NAMES)

        plan = _with_phases(base, values, self._NAMES)
        refined, _ = refine(
            plan, self.robot, self.limits, resolve, lambda line: None, self._NAMES, launch
        )
        return refined


class PhaseAReplanner(_Replanner):
    """Re-plans phase A of ``plan`` from a measured post-impact state.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phase A is the warm start, its theta_eq the goal).
        margins: the settings whose margins the re-plan keeps (clearance, normal-force
            margin, friction margin); default the plan's. The normal-force and friction
            margins are the NLP's parameters, the clearance is built into it.
    """

    _KIND, _NAMES = "A", ("A",)

    def replan(self, x_start: np.ndarray, latest_end: float) -> GaitPlan | None:
        """The plan with phase A re-solved from ``x_start`` (theta, theta_dot), lasting at most
        ``latest_end`` [s] (so that the cycle keeps its time), or None if IPOPT does not
        converge or the result cannot be made to pass its dense check."""
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start).reshape(4, 1),
            "latest_end": latest_end,
        }
        guess = _remaining(self.robot, self.plan, "A", 0.0)
        return self._solve(parameters, guess, REPLAN_ITERATIONS, self.plan)


class FlightReplanner(_Replanner):
    """Re-plans the rest of the flight and phase A of ``plan`` from a measured flight state.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its flight and phase A are the warm start, its theta_eq the goal).
    """

    _KIND, _NAMES = "F", ("F", "A")

    def replan(
        self,
        x_start: np.ndarray,
        com: np.ndarray,
        com_velocity: np.ndarray,
        latest_end: float,
        current: GaitPlan | None = None,
        elapsed: float = 0.0,
        since_liftoff: float = 0.0,
        torque: float | None = None,
    ) -> GaitPlan | None:
        """The plan with the flight and phase A re-solved, or None if IPOPT does not converge
        or the result cannot be made to pass its dense check.

        Args:
            x_start: (theta, theta_dot) now (4,) [rad, rad/s].
            com: the CoM relative to the take-off foot (2,) [m] (the foot's ground is the
                take-off ground: the controller is not told the landing ground).
            com_velocity: the CoM velocity (2,) [m/s].
            latest_end: the longest phase A [s] (so that the cycle keeps its time).
            current: the plan being tracked (default ``plan``): its flight after ``elapsed``
                and its phase A are the warm start.
            elapsed: time into ``current``'s flight [s].
            since_liftoff: flight time so far [s] (the swing profile counts from the lift-off).
            torque: the torque now [N m] after the lift-off (the torque is continuous in
                flight); None at the lift-off (the torque may jump there).
        """
        current = self.plan if current is None else current
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start, dtype=float).reshape(4, 1),
            "c0": np.asarray(com, dtype=float).reshape(2, 1),
            "vc0": np.asarray(com_velocity, dtype=float).reshape(2, 1),
            "latest_end": latest_end,
            "theta_td_near": current.knots["F"][:2, -1:],
            "theta_td_plan": self.plan.knots["F"][:2, -1:],
            "since_liftoff": since_liftoff,
            "torque_now": 0.0 if torque is None else torque,
            "torque_continuous": float(torque is not None),
        }
        guess = {
            **_remaining(self.robot, current, "A", 0.0),
            **_remaining(self.robot, current, "F", elapsed),
            "step": np.array([[self.plan.command.step]]),
        }
        launch = Launch(np.asarray(com, dtype=float), np.asarray(com_velocity, dtype=float))
        return self._solve(parameters, guess, REPLAN_ITERATIONS, self.plan, launch)


class PhaseBReplanner(_Replanner):
    """Re-plans the rest of phase B of ``plan`` from a measured stance state (after a push), to
    the plan's release state, so that the plan's torque step releases the foot as planned.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phase B is the warm start, its release state the goal).
    """

    _KIND, _NAMES = "B", ("B",)

    def replan(
        self,
        x_start: np.ndarray,
        shortest: float,
        longest: float,
        current: GaitPlan | None = None,
        elapsed: float = 0.0,
    ) -> GaitPlan | None:
        """``current`` with phase B re-solved from ``x_start`` to its release state, or None if
        IPOPT does not converge within :data:`B_ITERATIONS` or the result cannot be made to
        pass its dense check (:attr:`last` holds the last solve).

        Args:
            x_start: (theta, theta_dot) now (4,) [rad, rad/s], the foot pinned.
            shortest: the shortest rest of phase B [s].
            longest: the longest rest of phase B [s].
            current: the plan being tracked (default ``plan``): its phase B after ``elapsed``
                is the warm start, its release state the goal.
            elapsed: time into ``current``'s phase B [s].
        """
        current = self.plan if current is None else current
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start, dtype=float).reshape(4, 1),
            "x_liftoff": current.knots["B"][:, -1:],
            "shortest": shortest,
            "longest": longest,
        }
        guess = _remaining(self.robot, current, "B", elapsed)
        return self._solve(parameters, guess, B_ITERATIONS, current)


class TailReplanner(_Replanner):
    """Re-plans the cycle's tail from a measured stance state in phase B: the rest of phase B,
    the torque release at a free lift-off state, the flight to the touchdown at the command's
    step near the planned posture, and phase A to rest.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phases are the warm start, its theta_eq the goal).
    """

    _KIND, _NAMES = "tail", ("B", "F", "A")

    def __init__(self, robot: Acrobot, plan: GaitPlan) -> None:
        super().__init__(robot, plan)
        self._parameters.update(
            theta_td_near=plan.knots["F"][:2, -1:], theta_td_plan=plan.knots["F"][:2, -1:]
        )

    def replan(
        self,
        x_start: np.ndarray,
        shortest: float,
        longest: float,
        latest_end: float,
        current: GaitPlan | None = None,
        elapsed: float = 0.0,
    ) -> GaitPlan | None:
        """The plan with phases B, F and A re-solved from ``x_start``, or None if IPOPT does
        not converge or the result cannot be made to pass its dense check (:attr:`last` holds
        the last solve).

        Args:
            x_start: (theta, theta_dot) now (4,) [rad, rad/s], the foot pinned.
            shortest: the shortest rest of phase B [s].
            longest: the longest rest of phase B [s].
            latest_end: the longest phase A [s].
            current: the plan being tracked (default ``plan``): its phase B after ``elapsed``,
                its flight and phase A are the warm start.
            elapsed: time into ``current``'s phase B [s].
        """
        current = self.plan if current is None else current
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start, dtype=float).reshape(4, 1),
            "shortest": shortest,
            "longest": longest,
            "latest_end": latest_end,
        }
        guess = {
            **_remaining(self.robot, current, "A", 0.0),
            **_remaining(self.robot, current, "F", 0.0),
            **_remaining(self.robot, current, "B", elapsed),
        }
        return self._solve(parameters, guess, TAIL_ITERATIONS, self.plan)
