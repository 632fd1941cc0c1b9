"""The re-planning problems (:mod:`pinhop.plan.replan`): phase A to rest, the rest of the flight
with phase A, the rest of phase B to the plan's release, and the cycle's tail from a pushed
phase B, each an NLP built once per robot and settings (with the dense check's extra points at
the first re-plan that needs them), and the warm starts from a plan.
"""

from __future__ import annotations

import json
from dataclasses import replace

import casadi as ca
import numpy as np

from pinhop.plan.cycle import command_parameters
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.junctions import (
    flight_path_constraints,
    flight_start,
    torque_release,
    touchdown,
)
from pinhop.plan.nlp import NLP
from pinhop.plan.phases import Phase, PhaseFunctions, collocate, stance_path_constraints
from pinhop.plan.solve import phase_functions
from pinhop.robot.model import Acrobot

__all__ = [
    "B_ITERATIONS",
    "LEAST_LEFT",
    "POSTURE_WEIGHT",
    "REPLAN_ITERATIONS",
    "TAIL_ITERATIONS",
    "parameters_of",
    "problem",
    "remaining",
    "with_phases",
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


def parameters_of(robot: Acrobot, plan: GaitPlan) -> dict[str, object]:
    """The NLP parameters every re-plan of ``plan`` shares (rest, margins, torque bound)."""
    cycle = command_parameters(robot, plan.command, plan.settings)
    return {
        "theta_eq": plan.theta_eq.reshape(2, 1),
        "tau_hold": plan.tau_hold,
        "mu_c": cycle["mu_c"],
        "lambda_min": cycle["lambda_min"],
        "torque_bound": cycle["torque_bound"],
    }


def problem(robot: Acrobot, plan: GaitPlan, kind: str, extra_points: bool = False) -> NLP:
    """The re-planning NLP of ``kind`` ("A", "F", "B" or "tail"), built once per robot and
    settings (with the dense check's extra points: at the first re-plan that needs them)."""
    key = json.dumps([kind, robot.urdf_sha, plan.settings.key(), extra_points], sort_keys=True)
    if key not in _problems:
        build = {"A": _build, "F": _build_flight, "B": _build_b, "tail": _build_tail}[kind]
        _problems[key] = build(robot, plan, phase_functions(robot), extra_points)
    return _problems[key]


def with_phases(plan: GaitPlan, values: dict[str, np.ndarray], names: tuple[str, ...]) -> GaitPlan:
    """``plan`` with the phases ``names`` replaced by a solution's."""
    return replace(
        plan,
        durations={**plan.durations, **{n: float(values[f"T_{n}"][0, 0]) for n in names}},
        knots={**plan.knots, **{n: values[f"X_{n}"].copy() for n in names}},
        torques={**plan.torques, **{n: values[f"U_{n}"].ravel().copy() for n in names}},
        _splines={},
    )


def remaining(robot: Acrobot, plan: GaitPlan, name: str, elapsed: float) -> dict[str, np.ndarray]:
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
        f"X_{name}": plan.state(name, times).T,
        f"U_{name}": np.asarray(plan.torque(name, times), dtype=float).reshape(1, -1),
        f"T_{name}": np.array([[left]]),
    }
