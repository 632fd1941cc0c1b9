"""One hop of the paper's sections 3 and 4: the lift-off controller in stance, then the
flight controller (the paper's formulations, on its ideal contact; the gait of
:mod:`pinhop.gait` plans the whole cycle instead)."""

from __future__ import annotations

import numpy as np

from pinhop.errors import ControllerError
from pinhop.sim.hybrid import Controller
from pinhop.sim.trajectory import Event

__all__ = ["HopController"]


class HopController:
    """One hop: the lift-off controller in stance, the flight controller in flight.

    Args:
        liftoff: the lift-off controller (section 3); None before the first lift-off stance.
        flight: the flight controller (section 4), e.g. with the lift-off plan's planner.
    """

    def __init__(self, liftoff: Controller | None, flight: Controller) -> None:
        self.liftoff, self.flight = liftoff, flight

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        controller = self.liftoff if phase == "stance" else self.flight
        if controller is None:
            raise ControllerError(f"a stance at t={t} s with no lift-off controller, expected one")
        return controller.torque(t, q, v, phase)

    def on_event(self, event: Event) -> None:
        for controller in (self.liftoff, self.flight):
            hook = getattr(controller, "on_event", None)
            if callable(hook):
                hook(event)
