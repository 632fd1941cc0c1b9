"""The planner's entry point, :func:`plan_gait`: IPOPT on the cycle problem, started from a
shipped seed by continuation, the mesh checked and refined, plans cached, and an infeasible
command diagnosed (what binds, the largest feasible step at that speed).

Starts. The cycle NLP has many local optima (the pumping of phase B can go either way round),
so a plan is started from a solved cycle: the seed shipped with the package
(``seeds/nominal.json``, the nominal command planned from generic guesses by
``pinhop plan --save``), mirrored for a backward step (the robot is symmetric under x -> -x,
theta1 -> pi - theta1, theta2 -> -theta2), and carried to the requested command by
continuation in (step, cycle time). Only if that fails are generic guesses tried.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from pinhop.errors import InfeasibleError
from pinhop.model import Acrobot
from pinhop.plan.command import GaitCommand, PlanSettings
from pinhop.plan.cycle import PHASES, CycleProblem, build_cycle, command_parameters
from pinhop.plan.gait_plan import FORMAT, GaitPlan
from pinhop.plan.nlp import Solution
from pinhop.plan.phases import PhaseFunctions
from pinhop.plan.symbolic import SymbolicAcrobot

__all__ = [
    "InfeasibleCommandError",
    "largest_step",
    "phase_functions",
    "plan_gait",
    "solve_cycle",
    "urdf_sha",
]

_GENERIC_STARTS = 4
_CONTINUATION_STEP = 0.5  # [m] largest change of the step between two continuation stages
_CONTINUATION_TIME = 1.0  # [s] largest change of the cycle time between two stages
_BINDING_SLACK = 1e-5  # a group whose elastic slack exceeds this binds
_functions: dict[str, PhaseFunctions] = {}
_problems: dict[str, CycleProblem] = {}


class InfeasibleCommandError(InfeasibleError):
    """No cycle meets the command.

    Attributes:
        command: the command.
        binding: the constraint groups that bind (from the elastic problem).
        largest_step: the largest step found feasible at the command's speed [m] (None if not
            searched).
    """

    def __init__(
        self, command: GaitCommand, binding: list[str], largest_step: float | None
    ) -> None:
        self.command, self.binding, self.largest_step = command, binding, largest_step
        speed = "a free cycle time" if command.speed is None else f"{command.speed} m/s"
        largest = (
            ""
            if largest_step is None
            else (f"; largest feasible step at {speed}: {largest_step:.3f} m")
        )
        super().__init__(
            f"no gait cycle for step {command.step} m at {speed} (mu {command.mu}): "
            f"binding: {', '.join(binding) or 'unknown (the solver did not converge)'}{largest}"
        )


def phase_functions(robot: Acrobot) -> PhaseFunctions:
    """The CasADi phase functions of this robot (built once per URDF)."""
    key = urdf_sha(robot)
    if key not in _functions:
        _functions[key] = PhaseFunctions(SymbolicAcrobot(robot))
    return _functions[key]


def _problem(robot: Acrobot, settings: PlanSettings, elastic: bool) -> CycleProblem:
    """The built cycle problem for this robot and settings (kept for the process: building
    the solver costs seconds, a solve from a near start a fraction of one)."""
    key = json.dumps([urdf_sha(robot), settings.key(), elastic], sort_keys=True)
    if key not in _problems:
        _problems[key] = build_cycle(robot, phase_functions(robot), settings, elastic=elastic)
    return _problems[key]


def urdf_sha(robot: Acrobot) -> str:
    """A short hash of the robot's URDF text (cache keys)."""
    return hashlib.sha256(robot.urdf_xml.encode()).hexdigest()[:16]


def _plan_from(
    command: GaitCommand, settings: PlanSettings, solution: Solution, robot: Acrobot, wall: float
) -> GaitPlan:
    values = solution.values
    return GaitPlan(
        command=command,
        settings=settings,
        theta_eq=values["theta_eq"].ravel().copy(),
        tau_hold=float(values["tau_hold"][0, 0]),
        durations={
            **{name: float(values[f"T_{name}"][0, 0]) for name in PHASES},
            "rest": float(values["T_rest"][0, 0]),
        },
        knots={name: values[f"X_{name}"].copy() for name in PHASES},
        torques={name: values[f"U_{name}"].ravel().copy() for name in PHASES},
        cost=solution.cost,
        solver={"status": solution.status, "iterations": solution.iterations, "wall": wall},
        urdf_sha=urdf_sha(robot),
    )


def _guess_from(plan: GaitPlan, robot: Acrobot, settings: PlanSettings) -> dict[str, np.ndarray]:
    """The plan's solution on the mesh of ``settings`` (resampled where the mesh differs)."""
    guess: dict[str, np.ndarray] = {
        "theta_eq": plan.theta_eq.reshape(2, 1),
        "tau_hold": np.array([[plan.tau_hold]]),
        "T_rest": np.array([[plan.durations["rest"]]]),
    }
    for name in PHASES:
        n = 2 * settings.intervals[name] + 1
        guess[f"T_{name}"] = np.array([[plan.durations[name]]])
        if plan.knots[name].shape[1] == n:
            guess[f"X_{name}"] = plan.knots[name]
            guess[f"U_{name}"] = plan.torques[name].reshape(1, -1)
        else:
            t = np.linspace(0.0, plan.durations[name], n)
            guess[f"X_{name}"] = plan.state(robot, name, t).T
            guess[f"U_{name}"] = np.asarray(plan.torque(name, t)).reshape(1, -1)
    return guess


def _generic_guess(settings: PlanSettings, seed: int) -> dict[str, np.ndarray]:
    """A posture near the upright rest with a random swing of both joints in each phase."""
    rng = np.random.default_rng(seed)
    base = np.radians([100.0, -60.0])
    guess: dict[str, np.ndarray] = {"theta_eq": base.reshape(2, 1)}
    for name in PHASES:
        n = 2 * settings.intervals[name] + 1
        s = np.linspace(0.0, 1.0, n)
        duration = float(np.mean(settings.durations[name]))
        bump = np.sin(np.pi * s)
        th1 = base[0] + rng.normal(0.0, 0.3) * bump
        th2 = base[1] + rng.normal(0.0, 1.0) * bump
        rates = [np.gradient(th, s) / duration for th in (th1, th2)]
        guess[f"X_{name}"] = np.vstack([th1, th2, *rates])
        guess[f"T_{name}"] = np.array([[duration]])
    return guess


def mirrored(plan: GaitPlan) -> GaitPlan:
    """The mirror image of a cycle (x -> -x): the same gait stepping the other way."""
    flip = np.array([[-1.0], [-1.0], [-1.0], [-1.0]])
    shift = np.array([[math.pi], [0.0], [0.0], [0.0]])
    command = replace(
        plan.command,
        step=-plan.command.step,
        speed=None if plan.command.speed is None else -plan.command.speed,
    )
    return replace(
        plan,
        command=command,
        theta_eq=np.array([math.pi - plan.theta_eq[0], -plan.theta_eq[1]]),
        tau_hold=-plan.tau_hold,
        knots={k: shift + flip * x for k, x in plan.knots.items()},
        torques={k: -u for k, u in plan.torques.items()},
        _splines={},
    )


def solve_cycle(
    robot: Acrobot,
    command: GaitCommand,
    settings: PlanSettings,
    guess: dict[str, np.ndarray],
    elastic: bool = False,
) -> tuple[GaitPlan, Solution]:
    """One IPOPT solve of the cycle problem from ``guess``."""
    start = time.perf_counter()
    problem = _problem(robot, settings, elastic)
    parameters = command_parameters(robot, command, settings)
    solution = problem.nlp.solve(parameters, guess, settings.tolerance, settings.max_iterations)
    return _plan_from(command, settings, solution, robot, time.perf_counter() - start), solution


SEED_PATH = Path(str(resources.files("pinhop.plan"))) / "seeds" / "nominal.json"
"""The shipped seed: the nominal command's plan (written by ``pinhop plan --save``)."""


def _shipped_seed() -> GaitPlan | None:
    return GaitPlan.load(SEED_PATH) if SEED_PATH.is_file() else None


def _stages(start: GaitCommand, target: GaitCommand) -> list[GaitCommand]:
    """Commands from start to target by continuation in step and cycle time."""
    t0, t1 = start.cycle_time, target.cycle_time
    span_time = 0.0 if (t0 is None or t1 is None) else abs(t1 - t0)
    count = max(
        1,
        math.ceil(abs(target.step - start.step) / _CONTINUATION_STEP),
        math.ceil(span_time / _CONTINUATION_TIME),
    )
    stages = []
    for k in range(1, count + 1):
        s = k / count
        step = (1 - s) * start.step + s * target.step
        if k == count:
            stages.append(target)
        elif t1 is None or t0 is None or step == 0:
            stages.append(replace(target, step=step, speed=None))
        else:
            stages.append(replace(target, step=step, speed=step / ((1 - s) * t0 + s * t1)))
    return stages


def _continue(
    robot: Acrobot,
    plan: GaitPlan,
    target: GaitCommand,
    settings: PlanSettings,
    say: Callable[[str], None],
) -> GaitPlan | None:
    for stage in _stages(plan.command, target):
        candidate, solution = solve_cycle(
            robot, stage, settings, _guess_from(plan, robot, settings)
        )
        say(
            f"  continuation: step {stage.step:+.3f} m, speed {stage.speed} -> "
            f"{solution.status} ({solution.iterations} iterations)"
        )
        if not solution.success:
            return None
        plan = candidate
    return plan


def _refined(robot: Acrobot, plan: GaitPlan, say: Callable[[str], None]) -> GaitPlan:
    """Re-solve on a doubled mesh while the dense check finds a violated constraint."""
    for _ in range(plan.settings.refinements):
        check = plan.check(robot)
        broken = check.violations()
        if not broken:
            return plan
        settings = replace(
            plan.settings, intervals={k: 2 * n for k, n in plan.settings.intervals.items()}
        )
        say(f"  dense check: {', '.join(broken)} broken between knots; mesh doubled")
        candidate, solution = solve_cycle(
            robot, plan.command, settings, _guess_from(plan, robot, settings)
        )
        if not solution.success:
            break
        plan = candidate
    return plan


def _search(
    robot: Acrobot, command: GaitCommand, settings: PlanSettings, say: Callable[[str], None]
) -> GaitPlan | None:
    seed = _shipped_seed()
    if seed is not None:
        if command.step < 0:
            seed = mirrored(seed)
        plan = _continue(robot, replace(seed, settings=settings), command, settings, say)
        if plan is not None:
            return plan
    for k in range(_GENERIC_STARTS):
        candidate, solution = solve_cycle(robot, command, settings, _generic_guess(settings, k))
        say(f"  generic start {k}: {solution.status} ({solution.iterations} iterations)")
        if solution.success:
            return candidate
    return None


def _cache_path(
    robot: Acrobot, command: GaitCommand, settings: PlanSettings, cache_dir: Path
) -> Path:
    from pinhop import __version__

    text = json.dumps(
        [command.key(), settings.key(), urdf_sha(robot), __version__, FORMAT], sort_keys=True
    )
    return cache_dir / f"gait-{hashlib.sha256(text.encode()).hexdigest()[:20]}.json"


def plan_gait(
    robot: Acrobot,
    command: GaitCommand | None = None,
    settings: PlanSettings | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    diagnose: bool = True,
) -> GaitPlan:
    """Plan the hopping cycle that meets ``command`` (see the module docstring).

    Args:
        robot: the robot model the plan is made for.
        command: the gait command; default the nominal one (1.0 m at 0.3 m/s, mu = 1).
        settings: the planner's settings; default :class:`PlanSettings`.
        cache_dir: a folder for cached plans (key: command, settings, URDF, version).
        progress: called with one line per solve, e.g. ``print``.
        diagnose: on failure, name what binds and search the largest feasible step.

    Raises:
        InfeasibleCommandError: no cycle meets the command.
    """
    command = command or GaitCommand()
    settings = settings or PlanSettings()
    say = progress or (lambda line: None)
    path = None if cache_dir is None else _cache_path(robot, command, settings, Path(cache_dir))
    if path is not None and path.is_file():
        return GaitPlan.load(path)
    start = time.perf_counter()
    plan = _search(robot, command, settings, say)
    if plan is None:
        if not diagnose:
            raise InfeasibleCommandError(command, [], None)
        binding = binding_groups(robot, command, settings)
        raise InfeasibleCommandError(command, binding, largest_step(robot, command, settings, say))
    plan = _refined(robot, plan, say)
    plan.solver["wall_total"] = time.perf_counter() - start
    if path is not None:
        plan.save(path)
    return plan


def binding_groups(robot: Acrobot, command: GaitCommand, settings: PlanSettings) -> list[str]:
    """The constraint groups an elastic solve of the command has to violate."""
    seed = _shipped_seed()
    if seed is None:
        guess = _generic_guess(settings, 0)
    else:
        guess = _guess_from(mirrored(seed) if command.step < 0 else seed, robot, settings)
    _, solution = solve_cycle(robot, command, settings, guess, elastic=True)
    return sorted(g for g, s in solution.slacks.items() if s > _BINDING_SLACK)


def largest_step(
    robot: Acrobot,
    command: GaitCommand,
    settings: PlanSettings,
    progress: Callable[[str], None] | None = None,
    resolution: float = 0.01,
) -> float | None:
    """The largest |step| at the command's speed reached by continuation from the seed [m]
    (signed like the command's step; None if not even the seed's step plans).

    Grows the step by continuation stages of at most 0.5 m from the shipped seed until a
    solve fails, then bisects between the last feasible and the failed step to
    ``resolution``.
    """
    say = progress or (lambda line: None)
    sign = 1.0 if command.step >= 0 else -1.0

    def at(step: float) -> GaitCommand:
        speed = None if command.speed is None else sign * abs(command.speed)
        return replace(command, step=sign * step, speed=speed)

    seed = _shipped_seed()
    if seed is None:
        return None
    if sign < 0:
        seed = mirrored(seed)
    plan = _continue(
        robot, replace(seed, settings=settings), at(abs(seed.command.step)), settings, say
    )
    if plan is None:
        return None
    low, high = abs(seed.command.step), None
    while high is None:
        trial = low + _CONTINUATION_STEP
        candidate = _continue(robot, plan, at(trial), settings, say)
        if candidate is None:
            high = trial
        else:
            plan, low = candidate, trial
        if low > 10.0:
            return sign * low
    while high - low > resolution:
        middle = 0.5 * (low + high)
        candidate = _continue(robot, plan, at(middle), settings, say)
        if candidate is None:
            high = middle
        else:
            plan, low = candidate, middle
    return sign * low
