"""Where a plan starts: the shipped seeds (solved cycles of the family commands), their mirror
images, generic guesses, and the continuation stages that carry a solved cycle to a command.

The cycle NLP has many local optima (the pumping of phase B can go either way round), so a
plan is started from a solved cycle: the shipped seed nearest to the command (``seeds/*.json``,
each written by ``pinhop plan --save``), or its mirror image for the other direction (the
robot is symmetric under x -> -x, theta1 -> pi - theta1, theta2 -> -theta2), carried to the
command by continuation in (step, cycle time, mu). Generic guesses are the fallback.
"""

from __future__ import annotations

import functools
import math
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from pinhop.plan.command import GaitCommand, PlanSettings
from pinhop.plan.cycle import CYCLE_PHASES
from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import load_acrobot

__all__ = [
    "SEED_DIR",
    "distance",
    "generic_guess",
    "guess_from",
    "mirrored",
    "nearest_seeds",
    "seeds_and_mirrors",
    "shipped_seeds",
    "stages",
]

CONTINUATION_STEP = 0.5  # [m] largest change of the step between two continuation stages
CONTINUATION_TIME = 1.0  # [s] largest change of the cycle time between two stages
CONTINUATION_MU = 0.2  # largest change of the friction coefficient between two stages

SEED_DIR = Path(str(resources.files("pinhop.plan"))) / "seeds"
"""The shipped seeds: one solved cycle per family command (``pinhop plan --save``)."""


@functools.cache
def shipped_seeds() -> tuple[GaitPlan, ...]:
    """The seeds shipped with the package, read once."""
    robot = load_acrobot()  # the shipped URDF's: the seeds were planned for it
    return tuple(GaitPlan.load(path, robot) for path in sorted(SEED_DIR.glob("*.json")))


def distance(a: GaitCommand, b: GaitCommand) -> float:
    """Continuation stages between two commands (steps, cycle times and mu on the stage
    scales; a command with a free cycle time counts half a stage from one with a speed; any
    other difference, such as the torque budget, one stage)."""
    ta, tb = a.cycle_time, b.cycle_time
    if ta is None or tb is None:
        time = 0.0 if ta is None and tb is None else 0.5
    else:
        time = abs(ta - tb) / CONTINUATION_TIME
    others = replace(a, step=b.step, speed=b.speed, mu=b.mu) != b
    return (
        abs(a.step - b.step) / CONTINUATION_STEP
        + time
        + abs(a.mu - b.mu) / CONTINUATION_MU
        + float(others)
    )


def seeds_and_mirrors() -> list[GaitPlan]:
    """The shipped seeds and the mirror images of those that step."""
    seeds = list(shipped_seeds())
    return seeds + [mirrored(seed) for seed in seeds if seed.command.step != 0]


def nearest_seeds(command: GaitCommand, count: int) -> list[GaitPlan]:
    """The ``count`` shipped seeds (or their mirror images) nearest to ``command``."""
    candidates = seeds_and_mirrors()
    return sorted(candidates, key=lambda seed: distance(seed.command, command))[:count]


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


def point_fractions(settings: PlanSettings, name: str) -> np.ndarray:
    """The knots and midpoints of phase ``name`` as fractions of its duration (2N + 1,)."""
    fractions = settings.interval_fractions(name)
    starts = np.concatenate([[0.0], np.cumsum(fractions)[:-1]])
    return np.append(np.ravel([starts, starts + fractions / 2], order="F"), 1.0)


def guess_from(plan: GaitPlan, settings: PlanSettings) -> dict[str, np.ndarray]:
    """The plan's solution on the mesh of ``settings`` (resampled where the mesh differs)."""
    guess: dict[str, np.ndarray] = {
        "theta_eq": plan.theta_eq.reshape(2, 1),
        "tau_hold": np.array([[plan.tau_hold]]),
        "T_rest": np.array([[plan.durations["rest"]]]),
    }
    for name in CYCLE_PHASES:
        guess[f"T_{name}"] = np.array([[plan.durations[name]]])
        same_mesh = plan.settings.intervals[name] == settings.intervals[name] and np.array_equal(
            plan.settings.interval_fractions(name), settings.interval_fractions(name)
        )
        if same_mesh:
            guess[f"X_{name}"] = plan.knots[name]
            guess[f"U_{name}"] = plan.torques[name].reshape(1, -1)
        else:
            t = point_fractions(settings, name) * plan.durations[name]
            guess[f"X_{name}"] = plan.state(name, t).T
            guess[f"U_{name}"] = np.asarray(plan.torque(name, t)).reshape(1, -1)
    return guess


def generic_guess(settings: PlanSettings, seed: int) -> dict[str, np.ndarray]:
    """A posture near the upright rest with a random swing of both joints in each phase."""
    rng = np.random.default_rng(seed)
    base = np.radians([100.0, -60.0])
    guess: dict[str, np.ndarray] = {"theta_eq": base.reshape(2, 1)}
    for name in CYCLE_PHASES:
        s = point_fractions(settings, name)
        duration = float(np.mean(settings.durations[name]))
        bump = np.sin(np.pi * s)
        th1 = base[0] + rng.normal(0.0, 0.3) * bump
        th2 = base[1] + rng.normal(0.0, 1.0) * bump
        rates = [np.gradient(th, s) / duration for th in (th1, th2)]
        guess[f"X_{name}"] = np.vstack([th1, th2, *rates])
        guess[f"T_{name}"] = np.array([[duration]])
    return guess


def stages(start: GaitCommand, target: GaitCommand) -> list[GaitCommand]:
    """Commands from start to target by continuation in step, cycle time and mu (the last
    one is the target)."""
    t0, t1 = start.cycle_time, target.cycle_time
    span_time = 0.0 if (t0 is None or t1 is None) else abs(t1 - t0)
    count = max(
        1,
        math.ceil(abs(target.step - start.step) / CONTINUATION_STEP),
        math.ceil(span_time / CONTINUATION_TIME),
        math.ceil(abs(target.mu - start.mu) / CONTINUATION_MU - 1e-9),
    )
    commands = []
    for k in range(1, count + 1):
        s = k / count
        step = (1 - s) * start.step + s * target.step
        mu = (1 - s) * start.mu + s * target.mu
        if k == count:
            commands.append(target)
        elif t1 is None or t0 is None or step == 0:
            commands.append(replace(target, step=step, speed=None, mu=mu))
        else:
            speed = step / ((1 - s) * t0 + s * t1)
            commands.append(replace(target, step=step, speed=speed, mu=mu))
    return commands
