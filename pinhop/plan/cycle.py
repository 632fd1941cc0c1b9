"""The whole hopping cycle as one periodic optimal-control problem (the paper's sections 3-5).

    rest at x_eq -> phase B (stance, eq. (6)) -> release -> flight (eq. (4), L conserved (7))
    -> touchdown impact -> phase A (stance) -> rest at x_eq, the foot moved by the step

One NLP holds every phase, so that the lift-off direction and momentum (section 3), the
touchdown posture (section 4) and the equilibrium x_eq (section 5) are what the optimum makes
them rather than hand-picked targets; the paper's targets can be imposed instead
(``GaitCommand.phi_d``, ``theta_td``). The cost is least effort int tau^2 dt (or least motor
energy) over the cycle, the rest included (tau_hold^2 T_rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from pinhop.plan.command import GaitCommand, PlanSettings, least_normal_force
from pinhop.plan.junctions import (
    flight_path_constraints,
    flight_start,
    rest_equilibrium,
    torque_release,
    touchdown,
)
from pinhop.plan.nlp import NLP
from pinhop.plan.phases import Phase, PhaseFunctions, collocate, stance_path_constraints
from pinhop.robot.model import Acrobot

__all__ = ["CYCLE_PHASES", "PARAMETERS", "CycleProblem", "build_cycle", "command_parameters"]

CYCLE_PHASES = ("B", "F", "A")
"""The collocated phases in cycle order: phase B, flight, phase A."""


PARAMETERS = (
    "step",
    "cycle_time",
    "free_time",
    "mu_c",
    "lambda_min",
    "torque_bound",
    "effort_weight",
    "work_weight",
    "phi_on",
    "phi_dir",
    "theta_td_on",
    "theta_td",
)
"""The command's entries in the NLP (one built solver serves every command)."""


@dataclass
class CycleProblem:
    """The assembled NLP and the handles to read its solution.

    Attributes:
        nlp: the NLP (variables ``X_B``, ``U_B``, ``T_B``, ... ``theta_eq``, ``tau_hold``,
            ``T_rest``; parameters :data:`PARAMETERS`).
        phases: the collocated phases by name.
        settings: the planner's settings.
    """

    nlp: NLP
    phases: dict[str, Phase]
    settings: PlanSettings


def command_parameters(robot: Acrobot, command: GaitCommand, settings: PlanSettings) -> dict:
    """The parameter values of :data:`PARAMETERS` for ``command`` (``lambda_min`` is the
    plan's bound: the command's lam_min plus the settings' normal-force margin)."""
    phi = 0.0 if command.phi_d is None else command.phi_d
    theta_td = (0.0, 0.0) if command.theta_td is None else command.theta_td
    return {
        "step": command.step,
        "cycle_time": 0.0 if command.cycle_time is None else command.cycle_time,
        "free_time": float(command.cycle_time is None),
        "mu_c": settings.friction_margin * command.mu,
        "lambda_min": settings.normal_force_margin + least_normal_force(command, robot),
        "torque_bound": command.torque_budget * robot.torque_limit,
        "effort_weight": float(command.objective == "effort"),
        "work_weight": float(command.objective == "work"),
        "phi_on": float(command.phi_d is not None),
        "phi_dir": np.array([[math.cos(phi)], [math.sin(phi)]]),
        "theta_td_on": float(command.theta_td is not None),
        "theta_td": np.array(theta_td, dtype=float).reshape(2, 1),
    }


def build_cycle(
    robot: Acrobot,
    functions: PhaseFunctions,
    settings: PlanSettings,
    elastic: bool = False,
    extra_points: bool = False,
) -> CycleProblem:
    """Assemble the cycle problem (see the module docstring); the command is a parameter;
    ``extra_points``: every phase with the dense check's extra constraint points
    (:func:`pinhop.plan.phases.collocate`)."""
    model = functions.model
    nlp = NLP(elastic=elastic)
    p = {
        name: nlp.parameter(name, (2, 1) if name in ("phi_dir", "theta_td") else (1, 1))
        for name in PARAMETERS
    }
    theta_eq, hold = rest_equilibrium(nlp, model, np.radians([95.0, -30.0]), p["torque_bound"])
    phases = {
        name: collocate(
            nlp,
            functions,
            name,
            "flight" if name == "F" else "stance",
            settings.interval_fractions(name),
            settings.durations[name],
            p["torque_bound"],
            robot.velocity_limit,
            settings.torque_rate,
            extra_points,
        )
        for name in CYCLE_PHASES
    }
    b, f, a = phases["B"], phases["F"], phases["A"]
    for stance in (b, a):
        stance_path_constraints(
            nlp, functions, stance, p["mu_c"], p["lambda_min"], settings.clearance
        )
    rest = ca.vertcat(theta_eq, 0.0, 0.0)
    nlp.constraint("dynamics", b.X[:, 0] - rest, 0.0, 0.0)
    nlp.constraint("dynamics", b.U[0, 0] - hold, 0.0, 0.0)
    x_lo = b.X[:, -1]
    torque_release(nlp, model, x_lo, f.U[0, 0], settings)
    nlp.constraint("dynamics", f.X[:, 0] - x_lo, 0.0, 0.0)
    c0, vc0 = flight_start(model, x_lo)
    flight_path_constraints(nlp, functions, f, c0, vc0, settings.clearance, settings.swing_height)
    dth_plus, _ = touchdown(nlp, model, f, c0, vc0, p["step"], p["mu_c"], settings)
    nlp.constraint("dynamics", a.X[:, 0] - ca.vertcat(f.X[:2, -1], dth_plus), 0.0, 0.0)
    nlp.constraint("dynamics", a.X[:, -1] - rest, 0.0, 0.0)
    nlp.constraint("dynamics", a.U[0, -1] - hold, 0.0, 0.0)
    _paper_targets(nlp, p, f, vc0)
    rest_low, rest_high = settings.durations["rest"]
    t_rest = nlp.variable("T_rest", (1, 1), 0.0, np.inf, rest_low)
    nlp.constraint("duration", t_rest, rest_low, rest_high)
    total = b.T + f.T + a.T + t_rest
    free = p["free_time"]
    # the speed sets the cycle time; without one, the rest is the shortest allowed
    timing = (1 - free) * (total - p["cycle_time"]) + free * (t_rest - rest_low)
    nlp.constraint("duration", timing, 0.0, 0.0)
    effort = b.effort + f.effort + a.effort + hold**2 * t_rest
    nlp.minimize(p["effort_weight"] * effort + p["work_weight"] * (b.work + f.work + a.work))
    return CycleProblem(nlp, phases, settings)


def _paper_targets(nlp: NLP, p: dict[str, ca.SX], flight: Phase, vc0: ca.SX) -> None:
    """Section 3's lift-off direction and section 4's touchdown posture, where imposed."""
    c, s = p["phi_dir"][0], p["phi_dir"][1]
    nlp.constraint("posture", p["phi_on"] * (vc0[1] * c - vc0[0] * s), 0.0, 0.0)
    nlp.constraint("posture", p["phi_on"] * (vc0[0] * c + vc0[1] * s), 0.0, np.inf)
    nlp.constraint("posture", p["theta_td_on"] * (flight.X[:2, -1] - p["theta_td"]), 0.0, 0.0)
