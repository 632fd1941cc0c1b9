"""The library's exception types.

Every error pinhop raises on bad input or an impossible request is a :class:`PinhopError`,
with a message that names the bad value and what was expected; where one input is at fault the
error also carries it as attributes (``name``, ``value``, ``expected``), so that a caller can
act on it without parsing the message::

    try:
        simulate(robot, controller, q, v, t_end=1.0, rate=-1)
    except StateError as error:
        error.name, error.value, error.expected  # "rate", -1, "a finite control rate > 0 [Hz]"
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pinhop.plan.command import GaitCommand

__all__ = [
    "ControllerError",
    "FigureError",
    "IdentificationError",
    "InfeasibleCommandError",
    "InfeasibleError",
    "ModelError",
    "NoTouchdownError",
    "OutputError",
    "PinhopError",
    "PlanningError",
    "SimulationError",
    "SingularityError",
    "SolverError",
    "StateError",
    "UnreachablePostureError",
    "ViewerError",
]


class PinhopError(Exception):
    """Base class of every error raised by pinhop.

    Args:
        message: what is wrong, naming the bad value and what was expected (``str(error)``).
        name: the input at fault (a parameter or field name), if one is.
        value: its bad value (None: not given).
        expected: what it should have been, in words.

    Attributes:
        name, value, expected: as given (None where not given).
    """

    def __init__(
        self,
        message: str = "",
        *,
        name: str | None = None,
        value: object = None,
        expected: str | None = None,
    ) -> None:
        super().__init__(message)
        self.name, self.value, self.expected = name, value, expected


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


class SolverError(PinhopError):
    """proxsuite did not return a solved status on a problem known to be feasible."""


class ViewerError(PinhopError, ValueError):
    """A trajectory or a setting given to a viewer is malformed."""


class FigureError(PinhopError, ValueError):
    """Arrays given to a plot are malformed."""


class OutputError(PinhopError, ValueError):
    """An output or reference was built with an invalid parameter, or a mode is unknown."""


class NoTouchdownError(InfeasibleError):
    """The CoM parabola never brings the foot to the ground in the touchdown posture."""


class UnreachablePostureError(InfeasibleError):
    """theta1_td lies outside the interval of theta1(t_f) the planner can reach.

    Attributes:
        interval: reachable (low, high) interval of theta1(t_f) [rad].
        target: the requested theta1_td [rad].
    """

    def __init__(self, message: str, interval: tuple[float, float], target: float) -> None:
        super().__init__(message)
        self.interval = interval
        self.target = target


class InfeasibleCommandError(InfeasibleError):
    """No cycle meets the command.

    Attributes:
        command: the command.
        binding: the constraint groups that bind (from the elastic problem).
        largest_step: the largest step found feasible at the command's speed [m] (None if not
            searched or none found).
        searched: whether the largest step was searched.
    """

    def __init__(
        self,
        command: GaitCommand,
        binding: list[str],
        largest_step: float | None,
        searched: bool = False,
    ) -> None:
        self.command, self.binding = command, binding
        self.largest_step, self.searched = largest_step, searched
        speed = "a free cycle time" if command.speed is None else f"{command.speed} m/s"
        if largest_step is not None:
            largest = f"; largest feasible step at {speed}: {largest_step:.3f} m"
        elif searched:
            largest = f"; no step plans at {speed}"
        else:
            largest = ""
        super().__init__(
            f"no gait cycle for step {command.step} m at {speed} (mu {command.mu}): "
            f"binding: {', '.join(binding) or 'unknown (the solver did not converge)'}{largest}"
        )
