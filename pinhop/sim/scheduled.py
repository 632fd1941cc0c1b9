"""Simulation on a controller's schedule: the simulator runs to the stop the controller
declares, hands it the piece run, and asks for the next one (:func:`simulate_scheduled`).

As Drake's simulator asks a system for its next update time, the controller says where the
simulator must stop next (:class:`Stop`: a time, the events after which to stop, whether its
last torque holds across the stop) and acts there itself (a release, an identification's
deadline, a phase's end). A schedule is a process in SimPy's style: a generator that yields
its stops and is sent each :class:`Piece` the simulator ran, so that it decides the next stop
on what happened (a touchdown, a push, where the state is). The world's pushes are the
simulator's: a schedule never sees them before they act, only their events in the pieces.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinhop.push import Push
from pinhop.robot.model import Acrobot
from pinhop.sim.hybrid import Controller
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Trajectory

__all__ = ["Piece", "Schedule", "Stop", "simulate_scheduled"]


@dataclass(frozen=True)
class Stop:
    """Where a schedule asks the simulator to stop next.

    Attributes:
        t: run to this time [s] at most.
        after: event kinds after which the piece ends once the event is handled (e.g.
            ``("touchdown",)``).
        hold: sampled data: the torque of the last tick acts on from the stop until the next
            tick (no controller call at the stop); False calls the controller at the stop.
        after_push: if set, a piece with a push in [its start, t) ends this long after the
            push [s], so that the schedule can answer what the push's event handler changed.
    """

    t: float
    after: tuple[str, ...] = ()
    hold: bool = False
    after_push: float | None = None


@dataclass(frozen=True)
class Piece:
    """What the simulator ran for a :class:`Stop`: the trajectory, and the end [s] it ran to
    at most (the stop's time, or a push's wake-up; a fixed-step plant ends on its own grid)."""

    trajectory: Trajectory
    end: float


Schedule = Generator[Stop, Piece, None]
"""A controller's schedule: yields its stops, is sent each piece run, returns when done."""


def simulate_scheduled(
    robot: Acrobot,
    controller: Controller,
    schedule: Schedule,
    q0: np.ndarray,
    v0: np.ndarray,
    t0: float = 0.0,
    phase: str = "stance",
    simulator: Callable[..., Trajectory] = simulate,
    pushes: Callable[[], Sequence[Push]] = tuple,
    **options: Any,
) -> list[Trajectory]:
    """Simulate ``robot`` under ``controller`` from (q0, v0) at t0 [s] in ``phase``, piece by
    piece to the stops ``schedule`` declares, until it returns.

    Args:
        robot: the simulated robot.
        controller: the torque law (``torque``, ``on_event``) the simulator calls.
        schedule: the controller's stops (:data:`Schedule`), sent each :class:`Piece` run.
        q0, v0, t0, phase: the start.
        simulator: the plant's simulator, with the arguments of
            :func:`pinhop.sim.simulate.simulate` (e.g. MuJoCo's).
        pushes: the world's pushes from now on, asked before each piece (an experiment may
            time them from what it observed, e.g. a cycle's start).
        **options: passed to the simulator (``world``, ``rate``, ``progress``, ...).

    Returns:
        The pieces run, in order (:meth:`pinhop.sim.trajectory.Trajectory.concatenate` joins
        them); the run ends where the schedule returned.
    """
    q, v, t = q0, v0, float(t0)
    pieces: list[Trajectory] = []
    sampled = options.get("rate") is not None
    try:
        stop = next(schedule)
        while True:
            acting = list(pushes())
            end = stop.t
            if stop.after_push is not None:
                woken = [p.t + stop.after_push for p in acting if t <= p.t < stop.t]
                end = min([end, *woken])
            hold = float(pieces[-1].tau[-1]) if stop.hold and sampled and pieces else None
            piece = simulator(
                robot, controller, q, v, end, phase, t0=t, hold=hold,
                stop_after=stop.after, pushes=acting, **options,
            )  # fmt: skip
            pieces.append(piece)
            phase, q, v = piece.final
            t = piece.t_end
            stop = schedule.send(Piece(piece, end))
    except StopIteration:
        pass
    return pieces
