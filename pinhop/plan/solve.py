"""IPOPT on the cycle problem: one built solver per robot and settings, a solve from a guess,
continuation from a solved cycle, the search over the starts, and the refinement of a plan
until it passes its dense check (:mod:`pinhop.plan.dense`).

The search (:func:`search`): the nearest shipped seeds (:mod:`pinhop.plan.starts`) carried to
the command by continuation, each stage capped at ``PlanSettings.stage_iterations`` (a stage
from a solved neighbour converges in tens of iterations; one that has not converged by then
is not going to); then an elastic solve (:mod:`pinhop.plan.nlp`) from the last cycle the
continuation reached: if it needs no slack, its point starts a plain solve; if some group
needs slack, the command is taken as infeasible and that group is what binds. Only an elastic
solve that finds no binding group, but whose point does not solve, leads to the generic
guesses.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pinhop.plan.command import GaitCommand, PlanSettings
from pinhop.plan.cycle import CYCLE_PHASES, CycleProblem, build_cycle, command_parameters
from pinhop.plan.dense import refine
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.margins import Limits, PlanCheck
from pinhop.plan.nlp import Solution
from pinhop.plan.phases import PhaseFunctions
from pinhop.plan.starts import generic_guess, guess_from, nearest_seeds, stages
from pinhop.robot.model import Acrobot
from pinhop.robot.symbolic import SymbolicAcrobot

__all__ = [
    "Search",
    "continue_from",
    "from_elastic",
    "phase_functions",
    "search",
    "solve_cycle",
]

_GENERIC_STARTS = 4
_SEED_TRIES = 2  # nearest seeds tried by continuation
_BINDING_SLACK = 1e-5  # a group whose elastic slack exceeds this binds
_functions: dict[str, PhaseFunctions] = {}
_problems: dict[str, CycleProblem] = {}


def phase_functions(robot: Acrobot) -> PhaseFunctions:
    """The CasADi phase functions of this robot (built once per URDF)."""
    key = robot.urdf_sha
    if key not in _functions:
        _functions[key] = PhaseFunctions(SymbolicAcrobot(robot))
    return _functions[key]


def _problem(
    robot: Acrobot, settings: PlanSettings, elastic: bool, extra_points: bool = False
) -> CycleProblem:
    """The built cycle problem for this robot and settings (kept for the process: building
    the solver costs seconds, a solve from a near start a fraction of one)."""
    key = json.dumps([robot.urdf_sha, settings.key(), elastic, extra_points], sort_keys=True)
    if key not in _problems:
        _problems[key] = build_cycle(
            robot, phase_functions(robot), settings, elastic=elastic, extra_points=extra_points
        )
    return _problems[key]


def _plan_from(
    command: GaitCommand, settings: PlanSettings, solution: Solution, robot: Acrobot, wall: float
) -> GaitPlan:
    values = solution.values
    return GaitPlan(
        robot=robot,
        command=command,
        settings=settings,
        theta_eq=values["theta_eq"].ravel().copy(),
        tau_hold=float(values["tau_hold"][0, 0]),
        durations={
            **{name: float(values[f"T_{name}"][0, 0]) for name in CYCLE_PHASES},
            "rest": float(values["T_rest"][0, 0]),
        },
        knots={name: values[f"X_{name}"].copy() for name in CYCLE_PHASES},
        torques={name: values[f"U_{name}"].ravel().copy() for name in CYCLE_PHASES},
        cost=solution.cost,
        solver={"status": solution.status, "iterations": solution.iterations, "wall": wall},
    )


def solve_cycle(
    robot: Acrobot,
    command: GaitCommand,
    settings: PlanSettings,
    guess: dict[str, np.ndarray],
    elastic: bool = False,
    max_iterations: int | None = None,
    extra_points: dict[str, np.ndarray] | None = None,
) -> tuple[GaitPlan, Solution]:
    """One IPOPT solve of the cycle problem from ``guess`` (at most ``max_iterations``,
    default ``settings.max_iterations``); with ``extra_points`` (the parameters of
    :class:`pinhop.plan.dense.Placement`) on the problem that has them."""
    start = time.perf_counter()
    problem = _problem(robot, settings, elastic, extra_points is not None)
    parameters = {**command_parameters(robot, command, settings), **(extra_points or {})}
    cap = settings.max_iterations if max_iterations is None else max_iterations
    solution = problem.nlp.solve(parameters, guess, settings.tolerance, cap)
    return _plan_from(command, settings, solution, robot, time.perf_counter() - start), solution


def continue_from(
    robot: Acrobot,
    plan: GaitPlan,
    target: GaitCommand,
    settings: PlanSettings,
    say: Callable[[str], None],
) -> tuple[GaitPlan | None, GaitPlan]:
    """Carry a solved cycle to ``target`` by continuation (:func:`starts.stages`).

    Returns:
        (the plan of ``target`` or None if a stage failed, the last cycle solved on the way
        (``plan`` itself if the first stage failed)).
    """
    for stage in stages(plan.command, target):
        candidate, solution = solve_cycle(
            robot,
            stage,
            settings,
            guess_from(plan, settings),
            False,
            settings.stage_iterations,
        )
        say(
            f"  continuation: step {stage.step:+.3f} m, speed {stage.speed}, mu {stage.mu} -> "
            f"{solution.status} ({solution.iterations} iterations)"
        )
        if not solution.success:
            return None, plan
        plan = candidate
    return plan, plan


def refined(plan: GaitPlan, say: Callable[[str], None]) -> tuple[GaitPlan | None, PlanCheck]:
    """The plan made to pass its dense check (:func:`pinhop.plan.dense.refine`), or None;
    and its last dense margins."""
    robot, settings, guess = plan.robot, plan.settings, guess_from(plan, plan.settings)

    def resolve(points: dict[str, np.ndarray]) -> GaitPlan | None:
        candidate, solution = solve_cycle(robot, plan.command, settings, guess, extra_points=points)
        guess.update({k: v for k, v in solution.values.items() if k in guess})
        return candidate if solution.success else None

    return refine(plan, Limits.of(robot, plan.command, settings), resolve, say)


@dataclass
class Search:
    """The outcome of :func:`search`.

    Attributes:
        plan: the plan, or None.
        binding: the constraint groups an elastic solve had to relax (empty when planned).
        nearest: the cycle solved nearest to the command on the way (a start for the
            diagnosis), or None.
    """

    plan: GaitPlan | None
    binding: list[str]
    nearest: GaitPlan | None


def from_elastic(
    robot: Acrobot,
    command: GaitCommand,
    settings: PlanSettings,
    start: GaitPlan | None,
    say: Callable[[str], None],
) -> tuple[GaitPlan | None, list[str] | None]:
    """The elastic solve of ``command`` from ``start`` (a generic guess if None) decides.

    Returns:
        (the plan solved from the elastic point, []) if no group needs slack and that solve
        converges; (None, the binding groups) if some group needs slack; (None, None) if
        neither (the elastic solve did not converge, or the plain solve from its point).
    """
    guess = generic_guess(settings, 0) if start is None else guess_from(start, settings)
    _, elastic = solve_cycle(robot, command, settings, guess, elastic=True)
    binding = sorted(g for g, s in elastic.slacks.items() if s > _BINDING_SLACK)
    say(f"  elastic solve: {elastic.status}; binding: {', '.join(binding) or 'none'}")
    if not elastic.success:
        return None, None
    if binding:
        return None, binding
    values = {k: v for k, v in elastic.values.items() if not k.startswith("slack_")}
    plan, solution = solve_cycle(robot, command, settings, values)
    say(f"  from the elastic point: {solution.status} ({solution.iterations} iterations)")
    return (plan, []) if solution.success else (None, None)


def search(
    robot: Acrobot, command: GaitCommand, settings: PlanSettings, say: Callable[[str], None]
) -> Search:
    """Plan ``command`` from the starts (module docstring)."""
    nearest = None
    for seed in nearest_seeds(command, _SEED_TRIES):
        plan, reached = continue_from(robot, seed, command, settings, say)
        if plan is not None:
            return Search(plan, [], plan)
        nearest = nearest or reached
    plan, binding = from_elastic(robot, command, settings, nearest, say)
    if plan is not None or binding:
        return Search(plan, binding or [], nearest if plan is None else plan)
    for k in range(_GENERIC_STARTS):
        plan, solution = solve_cycle(robot, command, settings, generic_guess(settings, k))
        say(f"  generic start {k}: {solution.status} ({solution.iterations} iterations)")
        if solution.success:
            return Search(plan, [], plan)
    return Search(None, [], nearest)
