"""The planner's entry point, :func:`plan_gait`: a cached plan, or the search from the
shipped seeds (:mod:`pinhop.plan.solve`), refined until it passes its dense check
(:mod:`pinhop.plan.dense`; a plan that cannot be made to is refused), and an infeasible
command diagnosed (:mod:`pinhop.plan.diagnose`: what binds, the largest step at
that speed).
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable
from pathlib import Path

from pinhop.plan.command import GaitCommand, PlanSettings
from pinhop.plan.diagnose import InfeasibleCommandError, duration_binding, largest_step
from pinhop.plan.gait_plan import FORMAT, GaitPlan
from pinhop.plan.solve import refined, search
from pinhop.robot.model import Acrobot

__all__ = ["plan_gait"]


def _cache_path(
    robot: Acrobot, command: GaitCommand, settings: PlanSettings, cache_dir: Path
) -> Path:
    from pinhop import __version__

    text = json.dumps(
        [command.key(), settings.key(), robot.urdf_sha, __version__, FORMAT], sort_keys=True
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
    """Plan the hopping cycle that meets ``command``.

    Args:
        robot: the robot model the plan is made for.
        command: the gait command; default the nominal one (1.0 m at 0.3 m/s, mu = 1).
        settings: the planner's settings; default :class:`PlanSettings`.
        cache_dir: a folder for cached plans (key: command, settings, URDF, version).
        progress: called with one line per solve, e.g. ``print``.
        diagnose: on failure, also search the largest feasible step at the command's speed.

    Raises:
        InfeasibleCommandError: no cycle meets the command (with what binds), or the one found
            cannot be made to pass its dense check (the groups broken between the knots).
    """
    command = command or GaitCommand()
    settings = settings or PlanSettings()
    say = progress or (lambda line: None)
    path = None if cache_dir is None else _cache_path(robot, command, settings, Path(cache_dir))
    if path is not None and path.is_file():
        return GaitPlan.load(path, robot)
    start = time.perf_counter()
    searched = not duration_binding(command, settings)
    if searched:
        outcome = search(robot, command, settings, say)
        found, binding = outcome.plan, outcome.binding
    else:
        found, binding = None, ["duration"]
    if found is None:
        largest = None
        if diagnose:
            largest = largest_step(robot, command, settings, say, searched=searched)
        raise InfeasibleCommandError(command, binding, largest, searched=diagnose)
    plan, check = refined(found, say)
    if plan is None:
        broken = [f"{group} between the knots" for group in check.violations()]
        raise InfeasibleCommandError(command, broken, None)
    plan.solver["wall_total"] = time.perf_counter() - start
    if path is not None:
        plan.save(path)
    return plan
