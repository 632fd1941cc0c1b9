"""Re-planning phase A from the state the touchdown actually left (section 5's phase A).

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
"""

from __future__ import annotations

import json
from dataclasses import replace

import casadi as ca
import numpy as np

from pinhop.model import Acrobot
from pinhop.plan.cycle import command_parameters
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.nlp import NLP
from pinhop.plan.phases import PhaseFunctions, collocate, stance_path_constraints
from pinhop.plan.solve import phase_functions, urdf_sha

__all__ = ["PhaseAReplanner"]

_problems: dict[str, NLP] = {}


def _build(robot: Acrobot, plan: GaitPlan, functions: PhaseFunctions) -> NLP:
    settings = plan.settings
    nlp = NLP()
    start = nlp.parameter("x_start", (4, 1))
    theta_eq = nlp.parameter("theta_eq", (2, 1))
    hold = nlp.parameter("tau_hold")
    mu_c = nlp.parameter("mu_c")
    lambda_min = nlp.parameter("lambda_min")
    bound = nlp.parameter("torque_bound")
    latest = nlp.parameter("latest_end")
    phase = collocate(
        nlp,
        functions,
        "A",
        "stance",
        settings.interval_fractions("A"),
        settings.durations["A"],
        bound,
        robot.velocity_limit,
        settings.torque_rate,
    )
    stance_path_constraints(nlp, functions, phase, mu_c, lambda_min, settings.clearance)
    nlp.constraint("duration", phase.T - latest, -np.inf, 0.0)
    nlp.constraint("dynamics", phase.X[:, 0] - start, 0.0, 0.0)
    nlp.constraint("dynamics", phase.X[:, -1] - ca.vertcat(theta_eq, 0.0, 0.0), 0.0, 0.0)
    nlp.constraint("dynamics", phase.U[0, -1] - hold, 0.0, 0.0)
    nlp.minimize(phase.effort)
    return nlp


class PhaseAReplanner:
    """Re-plans phase A of ``plan`` from a measured post-impact state.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phase A is the warm start, its theta_eq the goal).
    """

    def __init__(self, robot: Acrobot, plan: GaitPlan) -> None:
        self.robot, self.plan = robot, plan
        key = json.dumps([urdf_sha(robot), plan.settings.key()], sort_keys=True)
        if key not in _problems:
            _problems[key] = _build(robot, plan, phase_functions(robot))
        self._nlp = _problems[key]
        cycle = command_parameters(robot, plan.command, plan.settings)
        self._parameters = {
            "theta_eq": plan.theta_eq.reshape(2, 1),
            "tau_hold": plan.tau_hold,
            "mu_c": cycle["mu_c"],
            "lambda_min": cycle["lambda_min"],
            "torque_bound": cycle["torque_bound"],
        }

    def replan(self, x_start: np.ndarray, latest_end: float) -> GaitPlan | None:
        """The plan with phase A re-solved from ``x_start`` (theta, theta_dot), lasting at most
        ``latest_end`` [s] (so that the cycle keeps its time), or None if IPOPT does not
        converge."""
        plan = self.plan
        guess = {
            "X_A": plan.knots["A"],
            "U_A": plan.torques["A"].reshape(1, -1),
            "T_A": np.array([[plan.durations["A"]]]),
        }
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start).reshape(4, 1),
            "latest_end": latest_end,
        }
        settings = plan.settings
        solution = self._nlp.solve(parameters, guess, settings.tolerance, settings.max_iterations)
        if not solution.success:
            return None
        values = solution.values
        return replace(
            plan,
            durations={**plan.durations, "A": float(values["T_A"][0, 0])},
            knots={**plan.knots, "A": values["X_A"].copy()},
            torques={**plan.torques, "A": values["U_A"].ravel().copy()},
            _splines={},
        )
