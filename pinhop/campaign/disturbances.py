"""Disturbance draws of the robustness campaign (issue 11, categories a-d).

Each trial is one :class:`TrialSpec`, drawn from its own seed (an integer, the ``seed`` column of
the campaign's table) by :func:`sample_trial`, so one trial replays from its category and seed
alone. Draws are uniform and independent:

- ``model``: m1, m2 each within +-10 %, I1, I2 (about the link CoM) each within +-20 %, c1, c2
  each within +-5 %, relative to the nominal robot, all drawn at once; the plant is the robot of
  those parameters, the controllers keep the nominal model.
- ``push``: one impulse at the CoM per cycle, its size uniform in [0, 0.5] N s, its direction
  uniform in the plane, at a time uniform within one phase of the *planned* cycle: cycle k's
  phase is B, flight, A in turn (k = 0, 1, 2, 3, ...), so a third of the pushes fall in each.
- ``terrain``: ground steps, each landing spot up to +-2 cm above or below the take-off spot;
  the edges lie halfway between consecutive nominal foot positions, x = (k + 1/2) step, the
  heights add up.
- ``friction``: the world's mu uniform in [0.8, 1.0] times the planner's mu.

Each spec has one ``size`` for the survival-by-size figure: the largest relative deviation as a
fraction of its bound (model), the largest push [N s], the largest step [m], the relative drop
of mu (friction).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from pinhop.errors import PlanningError
from pinhop.plan.gait_plan import GaitPlan
from pinhop.push import Push
from pinhop.robot.model import AcrobotParams
from pinhop.world import Ground, World

__all__ = [
    "CATEGORIES",
    "MODEL_BOUNDS",
    "MU_LOW",
    "PUSH_MAX",
    "PUSH_PHASES",
    "STEP_MAX",
    "TrialSpec",
    "category_seeds",
    "sample_trial",
]

CATEGORIES = ("model", "push", "terrain", "friction")
MODEL_BOUNDS = {"m1": 0.10, "m2": 0.10, "I1": 0.20, "I2": 0.20, "c1": 0.05, "c2": 0.05}
PUSH_MAX = 0.5  # [N s]
PUSH_PHASES = ("B", "F", "A")
STEP_MAX = 0.02  # [m]
MU_LOW = 0.8  # least world mu / planner mu


@dataclass(frozen=True)
class TrialSpec:
    """One trial's disturbance (module docstring).

    Attributes:
        category: one of :data:`CATEGORIES`.
        seed: the trial's seed (``np.random.default_rng(seed)`` draws it).
        cycles: number of cycles.
        size: the disturbance's size (module docstring; units per category).
        params: the plant's parameters (model error), else None (the nominal plant).
        pushes: (t [s], P_x [N s], P_z [N s], phase) per cycle (pushes), else ().
        steps: (edge x [m], height from there on [m]) of the ground (terrain), else ().
        mu: the world's friction coefficient.
    """

    category: str
    seed: int
    cycles: int
    size: float
    params: AcrobotParams | None = None
    pushes: tuple[tuple[float, float, float, str], ...] = ()
    steps: tuple[tuple[float, float], ...] = ()
    mu: float = 1.0

    def world(self) -> World:
        """The world the plant runs in."""
        return World(ground=Ground.steps(self.steps), mu=self.mu)

    def push_list(self) -> list[Push]:
        """The pushes as simulator inputs."""
        return [Push(t, (px, pz)) for t, px, pz, _ in self.pushes]

    def to_json(self) -> dict[str, object]:
        data = asdict(self)
        data["params"] = None if self.params is None else asdict(self.params)
        return data


def category_seeds(seed: int, trials: int) -> dict[str, list[int]]:
    """One integer seed per trial and category, children of ``SeedSequence(seed)``.

    Args:
        seed: the campaign's seed (an integer >= 0).
        trials: trials per category (>= 1).

    Raises:
        PlanningError: a seed or a trial count out of range.
    """
    if not (isinstance(seed, int) and seed >= 0):
        raise PlanningError(f"seed={seed!r}, expected an integer >= 0")
    if not (isinstance(trials, int) and trials >= 1):
        raise PlanningError(f"trials={trials!r}, expected an integer >= 1")
    children = np.random.SeedSequence(seed).spawn(len(CATEGORIES))
    return {
        name: [int(c.generate_state(1, np.uint64)[0]) for c in child.spawn(trials)]
        for name, child in zip(CATEGORIES, children, strict=True)
    }


def sample_trial(
    category: str, seed: int, cycles: int, plan: GaitPlan, nominal: AcrobotParams
) -> TrialSpec:
    """Draw one trial of ``category`` from ``seed`` (module docstring).

    Args:
        category: one of :data:`CATEGORIES`.
        seed: the trial's seed (an integer >= 0).
        cycles: number of cycles (>= 1): one push or one step per cycle.
        plan: the gait plan (its durations place the pushes, its step the ground's edges,
            its mu the world's).
        nominal: the nominal robot's parameters (model error is relative to them).

    Raises:
        PlanningError: an unknown category, or a seed or cycle count out of range.
    """
    if category not in CATEGORIES:
        raise PlanningError(f"category={category!r}, expected one of {CATEGORIES}")
    if not (isinstance(seed, int) and seed >= 0):
        raise PlanningError(f"seed={seed!r}, expected an integer >= 0")
    if not (isinstance(cycles, int) and cycles >= 1):
        raise PlanningError(f"cycles={cycles!r}, expected an integer >= 1")
    rng = np.random.default_rng(seed)
    mu = plan.command.mu
    spec = TrialSpec(category, seed, cycles, 0.0, mu=mu)
    if category == "model":
        factors = {name: rng.uniform(-b, b) for name, b in MODEL_BOUNDS.items()}
        params = replace(
            nominal, **{name: getattr(nominal, name) * (1.0 + f) for name, f in factors.items()}
        )
        size = max(abs(f) / MODEL_BOUNDS[name] for name, f in factors.items())
        return replace(spec, size=size, params=params)
    if category == "push":
        pushes = tuple(_push(rng, plan, k) for k in range(cycles))
        return replace(spec, size=max(math.hypot(p[1], p[2]) for p in pushes), pushes=pushes)
    if category == "terrain":
        rises = rng.uniform(-STEP_MAX, STEP_MAX, cycles)
        heights = np.cumsum(rises)
        step = plan.command.step
        steps = tuple(((k + 0.5) * step, float(h)) for k, h in enumerate(heights))
        return replace(spec, size=float(np.abs(rises).max()), steps=steps)
    factor = rng.uniform(MU_LOW, 1.0)
    return replace(spec, size=1.0 - factor, mu=factor * mu)


def _push(rng: np.random.Generator, plan: GaitPlan, k: int) -> tuple[float, float, float, str]:
    """Cycle k's push: in phase PUSH_PHASES[k % 3] of the planned cycle k."""
    d = plan.durations
    phase = PUSH_PHASES[k % len(PUSH_PHASES)]
    start = k * sum(d.values()) + {"B": 0.0, "F": d["B"], "A": d["B"] + d["F"]}[phase]
    t = start + rng.uniform(0.0, d[phase])
    size = rng.uniform(0.0, PUSH_MAX)
    angle = rng.uniform(-math.pi, math.pi)
    return (float(t), size * math.cos(angle), size * math.sin(angle), phase)
