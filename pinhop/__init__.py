"""pinhop: model-based control of underactuated hopping robots, built on Pinocchio.

The first robot is the planar two-link acrobot of "A Control of underactuated hopping gait
systems: Acrobot example" (shared/paper.md), with conventions fixed in shared/DESIGN.md.
"""

import os
from pathlib import Path

from pinhop.contact.laws import Impact, StanceDynamics, stance_dynamics, touchdown_impact
from pinhop.errors import (
    ControllerError,
    InfeasibleError,
    ModelError,
    PinhopError,
    PlanningError,
    SimulationError,
    SingularityError,
    StateError,
)
from pinhop.push import Push
from pinhop.robot.model import Acrobot, AcrobotParams, load_acrobot
from pinhop.world import Ground, World

__version__ = "0.1.0"


def default_cache_dir() -> Path:
    """Where plans are cached: ``$XDG_CACHE_HOME/pinhop`` or ``~/.cache/pinhop`` (here, light to
    import, for the command lines; the compiled kernels have their own,
    :func:`pinhop.compiled.kernel_dir`)."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pinhop"


__all__ = [
    "Acrobot",
    "AcrobotParams",
    "ControllerError",
    "Ground",
    "Impact",
    "InfeasibleError",
    "ModelError",
    "PinhopError",
    "PlanningError",
    "Push",
    "SimulationError",
    "SingularityError",
    "StanceDynamics",
    "StateError",
    "World",
    "default_cache_dir",
    "load_acrobot",
    "stance_dynamics",
    "touchdown_impact",
]
