"""The library's exception types.

Every error pinhop raises on bad input or an impossible request is a :class:`PinhopError`,
with a message that names the bad value and what was expected.
"""

from __future__ import annotations

__all__ = [
    "ControllerError",
    "IdentificationError",
    "InfeasibleError",
    "ModelError",
    "PinhopError",
    "PlanningError",
    "SimulationError",
    "SingularityError",
    "StateError",
]


class PinhopError(Exception):
    """Base class of every error raised by pinhop."""


class ModelError(PinhopError, ValueError):
    """The robot description is missing, malformed or physically invalid."""


class StateError(PinhopError, ValueError):
    """A configuration or velocity has the wrong shape, is not finite, or is inconsistent."""


class ControllerError(PinhopError):
    """A controller returned something that is not a finite torque."""


class SimulationError(PinhopError):
    """The hybrid simulation cannot go on (event cap reached, integrator failure)."""


class PlanningError(PinhopError):
    """A planner found no solution for the requested target."""


class InfeasibleError(PlanningError):
    """The constraints of a problem (QP, target posture, lift-off) admit no solution."""


class SingularityError(PinhopError):
    """A decoupling term vanishes: the output lost its relative degree at this state."""


class IdentificationError(PinhopError):
    """The sensed motion does not determine the robot's parameters, or gives no physical robot."""
