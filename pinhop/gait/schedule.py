"""The gait controller's schedule: the stops it declares to the simulator, cycle after cycle
(:class:`GaitSchedule`, a :data:`pinhop.sim.scheduled.Schedule`).

Per cycle: phase B to its release (the controller's ``release_due``; a stop at its
identification's deadline and just after a push, whose re-plans may move the release), the
torque step and the flight to the touchdown, phase A to x_eq and at least :data:`_REST_MIN` of
rest, the rest prolonged until the state has settled (:data:`SETTLED`, at most
:data:`_REST_LONGEST` cycle times). An unplanned flight airborne at a stop is run to its
touchdown first. A stop in the middle of a tick holds the last tick's torque after a
touchdown or a push (sampled data); elsewhere the controller acts at the stop.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinhop.gait.controller import GaitController
from pinhop.gait.replanning import near
from pinhop.gait.tuning import _AFTER_PUSH, _REST_LONGEST, _REST_MIN, SETTLED
from pinhop.sim.scheduled import Piece, Schedule, Stop
from pinhop.sim.trajectory import Trajectory

__all__ = ["FAILURES", "CycleRun", "GaitSchedule"]

FAILURES = ("slip", "fall", "inconsistent_liftoff", "inconsistent_touchdown")
"""The physical events that end a run (a push, a lift-off or a touchdown does not)."""


@dataclass
class CycleRun:
    """One cycle as run: its index, start [s], pieces, the report of the plan its lift-off
    tracked, its outcome ("ok", a failure of :data:`FAILURES` or "no touchdown") and the
    controller's planned touchdown and torque step [s] (None: not reached)."""

    index: int
    start: float
    pieces: list[Trajectory] = field(default_factory=list)
    report: dict[str, Any] = field(default_factory=dict)
    outcome: str = "ok"
    touchdown_t: float | None = None
    release_t: float | None = None


_Steps = Generator[Stop, Piece, str]


class GaitSchedule:
    """The stops of ``cycles`` hopping cycles under ``controller`` (module docstring).

    Args:
        controller: the gait's controller, which the schedule starts, releases and notes at
            its stops.
        cycles: the number of cycles.
        flight_time: the planned flight [s] (the release's piece runs at most 1 s longer).
        say: called with one line per phase.
        finished: called with each cycle as it ends.
    """

    def __init__(
        self,
        controller: GaitController,
        cycles: int,
        flight_time: float,
        say: Callable[[str], None],
        finished: Callable[[CycleRun], None],
    ) -> None:
        self.controller, self.cycles = controller, cycles
        self._flight_time, self._say, self._finished = flight_time, say, finished
        self.runs: list[CycleRun] = []
        self.ended = "cycles"  # "cycles" once all ran, else the first outcome not "ok"
        self._q, self._v, self._t = np.zeros(4), np.zeros(4), 0.0

    @property
    def cycle_start(self) -> float:
        """The current cycle's start [s] (its phase B's)."""
        return self.runs[-1].start

    def stops(self, t0: float) -> Schedule:
        """The schedule from t0 [s], at rest at x_eq in stance."""
        self._t = t0
        controller, say = self.controller, self._say
        for k in range(self.cycles):
            t = self._t
            say(f"cycle {k + 1}/{self.cycles}: phase B from t = {t:.3f} s")
            controller.start_cycle(t)
            run = CycleRun(k, t)
            self.runs.append(run)
            outcome = yield from self._phase_b()
            run.report = controller.plan.report()  # the plan the lift-off tracks
            if outcome == "ok":
                controller.release(self._t)
                stop = Stop(self._t + self._flight_time + 1.0, ("touchdown",))
                _, last = self._take((yield stop))
                outcome = str(last) if last in FAILURES else "ok"
            if outcome == "ok" and controller.touchdown_t is not None:  # the planned touchdown
                say(f"cycle {k + 1}/{self.cycles}: phase A from t = {self._t:.3f} s")
                end = max(controller.cycle_end, controller.phase_a_end + _REST_MIN)
                outcome, _ = yield from self._run_to(end, _REST_MIN)
                if outcome == "ok":
                    outcome = yield from self._balance(run.start)
            elif outcome == "ok":
                outcome = "no touchdown"
            run.outcome = outcome
            run.touchdown_t, run.release_t = controller.touchdown_t, controller.release_t
            self._finished(run)
            if outcome != "ok":
                self.ended = outcome
                return

    def _phase_b(self) -> _Steps:
        """Phase B to its release (a push's unplanned flight airborne then lands first)."""
        controller, outcome = self.controller, "ok"
        while outcome == "ok" and controller.release_due > self._t + 1e-9:
            due, identified = controller.release_due, controller.deadline
            end = min([due, *([identified] if self._t + 1e-9 < identified < due else [])])
            outcome, end = yield from self._run_to(end, 0.0, _AFTER_PUSH)
            if end == due == controller.release_due:
                break  # at the release (a fixed-step plant, MuJoCo's, ends on its own grid)
        return outcome

    def _take(self, piece: Piece) -> tuple[str, str | None]:
        """Record a piece run: (the phase it ended in, its last event's kind or None)."""
        trajectory = piece.trajectory
        self.runs[-1].pieces.append(trajectory)
        phase, self._q, self._v = trajectory.final
        self._t = trajectory.t_end
        return phase, (trajectory.events[-1].kind if trajectory.events else None)

    def _run_to(
        self, end: float, rest: float, after_push: float | None = None
    ) -> Generator[Stop, Piece, tuple[str, float]]:
        """The stance to ``end`` [s] (woken ``after_push`` after a push, if set); an unplanned
        flight (a push's) still airborne then is run to its touchdown, followed by ``rest`` [s]
        of stance (none if 0). Returns (outcome, the first piece's end [s]); the outcome "ok",
        a failure event of :data:`FAILURES` or "no touchdown"."""
        stop_after: tuple[str, ...] = ()
        first: float | None = None
        while True:
            wake = after_push if first is None else None
            piece = yield Stop(end, stop_after, self._held(), wake)
            first = piece.end if first is None else first
            phase, last = self._take(piece)
            t = self._t
            if last in FAILURES:
                return str(last), first
            if phase == "flight" and stop_after:
                return "no touchdown", first
            if phase == "stance" and (not stop_after or rest <= 0):
                return "ok", first
            if phase == "flight":
                end, stop_after = t + 1.0, ("touchdown",)
            else:
                end, stop_after = max(self.controller.cycle_end, t + rest), ()

    def _held(self) -> bool:
        """Whether the last tick's torque acts on across the next stop: after a touchdown or
        a push that ended the cycle's last piece (sampled data: the torque of the last tick
        acts across an impact until the next)."""
        pieces = self.runs[-1].pieces
        impulse = pieces[-1].events[-1] if pieces and pieces[-1].events else None
        return impulse is not None and (
            impulse.kind == "touchdown"
            or (impulse.kind == "push" and pieces[-1].t_end - impulse.t <= 2 * _AFTER_PUSH)
        )

    def _balance(self, start: float) -> _Steps:
        """The rest prolonged, :data:`_REST_MIN` [s] at a time, until the state is back
        within :data:`SETTLED` of x_eq (at most :data:`_REST_LONGEST` cycle times from
        ``start``); a prolonged rest is a miss."""
        plan = self.controller.plan
        latest = start + _REST_LONGEST * sum(plan.durations.values())
        outcome, t_rest = "ok", self._t
        while outcome == "ok" and self._t < latest - 1e-9:
            q, v = self._q, self._v
            x = np.array([q[2], q[3], v[2], v[3]])
            if near(x, np.concatenate([plan.theta_eq, np.zeros(2)]), SETTLED):
                break
            end = min(self._t + _REST_MIN, latest)
            outcome, _ = yield from self._run_to(end, 0.0)
        if self._t > t_rest:
            prolonged = self._t - t_rest
            self.controller.note(t_rest, f"rest prolonged by {prolonged:.2f} s to balance at x_eq")
        return outcome
