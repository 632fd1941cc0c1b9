"""Why a command has no cycle: what binds, and the largest step that plans at its speed.

What binds comes from the search's elastic solve (:mod:`pinhop.plan.solve`), or at once, with
no solve, when the command's cycle time lies outside the sum of the phase-duration bounds.
The largest step is found by continuation on the step from the nearest solved cycle, then
bisection, each trial step judged by the planner's own rule (continuation, else the elastic
solve); it only searches steps whose cycle time the duration bounds allow.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from pinhop.errors import InfeasibleCommandError
from pinhop.plan.command import GaitCommand, PlanSettings
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.solve import continue_from, from_elastic, refined
from pinhop.plan.starts import CONTINUATION_STEP, distance, seeds_and_mirrors
from pinhop.robot.model import Acrobot

__all__ = ["InfeasibleCommandError", "cycle_time_bounds", "duration_binding", "largest_step"]

_MAX_STEP = 10.0  # [m] GaitCommand's largest |step|


def cycle_time_bounds(settings: PlanSettings) -> tuple[float, float]:
    """The shortest and longest cycle [s] the phase-duration bounds allow."""
    lows, highs = zip(*settings.durations.values(), strict=True)
    return sum(lows), sum(highs)


def duration_binding(command: GaitCommand, settings: PlanSettings) -> bool:
    """Whether the command's cycle time lies outside :func:`cycle_time_bounds`."""
    if command.cycle_time is None:
        return False
    shortest, longest = cycle_time_bounds(settings)
    return not shortest <= command.cycle_time <= longest


def _step_range(command: GaitCommand, settings: PlanSettings) -> tuple[float, float]:
    """The |step| range [m] whose cycle time at the command's speed the durations allow."""
    if command.speed is None:
        return 0.0, _MAX_STEP
    shortest, longest = cycle_time_bounds(settings)
    speed = abs(command.speed)
    return speed * shortest, min(_MAX_STEP, speed * longest)


def largest_step(
    robot: Acrobot,
    command: GaitCommand,
    settings: PlanSettings,
    progress: Callable[[str], None] | None = None,
    resolution: float = 0.01,
    searched: bool = False,
) -> float | None:
    """The largest |step| that plans at the command's speed [m] (signed like the command's
    step; None if no step in the durations' range plans).

    Starts from the shipped seed whose own step at this speed is nearest to it (the step
    moved into the range the duration bounds allow), grows the step by
    ``CONTINUATION_STEP`` from the last cycle planned until a trial step does not plan (by
    continuation, else the elastic solve: the planner's rule), then bisects between the last
    planned and the failed step to ``resolution``. With ``searched`` the command itself is
    known not to plan (the planner's search tried it), so when that first trial is the
    command it is not solved again.
    """
    say = progress or (lambda line: None)
    sign = 1.0 if command.step >= 0 else -1.0
    low_step, high_step = _step_range(command, settings)
    if low_step > high_step:
        return None

    def at(step: float) -> GaitCommand:
        speed = None if command.speed is None else sign * abs(command.speed)
        return replace(command, step=sign * step, speed=speed)

    def first(seed: GaitPlan) -> GaitCommand:
        return at(min(max(abs(seed.command.step), low_step), high_step))

    # the seed whose own step at this speed is nearest to it (its speed and mu nearest),
    # then the one nearest to the command
    target = at(min(max(abs(command.step), low_step), high_step))
    seed = min(
        seeds_and_mirrors(),
        key=lambda s: (distance(s.command, first(s)), distance(s.command, target)),
    )
    if searched and first(seed) == command:
        return None
    plan = _planned(robot, seed, first(seed), settings, say)
    if plan is None:
        return None
    low, high = abs(first(seed).step), None
    while high is None:
        trial = min(low + CONTINUATION_STEP, high_step)
        if trial <= low:
            return sign * low
        candidate = _planned(robot, plan, at(trial), settings, say)
        if candidate is None:
            high = trial
        else:
            plan, low = candidate, trial
    while high - low > resolution:
        middle = 0.5 * (low + high)
        candidate = _planned(robot, plan, at(middle), settings, say)
        if candidate is None:
            high = middle
        else:
            plan, low = candidate, middle
    return sign * low


def _planned(
    robot: Acrobot,
    start: GaitPlan,
    command: GaitCommand,
    settings: PlanSettings,
    say: Callable[[str], None],
) -> GaitPlan | None:
    """A cycle of ``command`` from ``start`` by the planner's own rule: continuation, else
    the elastic solve from the last cycle it reached (:func:`solve.from_elastic`), then
    refined until it passes its dense check (:func:`solve.refined`)."""
    plan, reached = continue_from(robot, start, command, settings, say)
    if plan is None:
        plan, _ = from_elastic(robot, command, settings, reached, say)
    return None if plan is None else refined(plan, say)[0]
