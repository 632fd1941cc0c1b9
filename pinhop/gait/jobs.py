"""The controller's slow jobs on the simulated clock (issue 26, deliverable 1, first step).

A slow job — a re-plan, anything iterative — starts from what the controller measured at a tick
(or an event) t_k and delivers at the first tick at or after t_k + L, L being its latency; until
then the fast loop goes on with what it has. The job's work is done at once on this machine
(its wall time measured), and its result is held back until the delivery tick, where the
controller applies it to the robot as it is by then: a re-plan is re-anchored, its plan's clock
starting at t_k, so that its tracker follows it from where it has got to (the TVLQR feedback
takes up the difference).

Latency modes (:class:`Latency`):

- ``none``: L = 0, the result acts at t_k itself (the stopped clock of the earlier releases,
  kept as the default of this first step so that every number stays as it was; a purpose met
  only so is not met);
- ``budget``: L is the kind's declared budget (:data:`BUDGETS`), deterministic;
- ``wall``: L is the job's measured wall time times ``factor`` (an onboard computer ``factor``
  times slower than this machine); a job over its budget is a miss.

Policies: one job per kind at a time; a trigger that comes again while one runs is skipped
(recorded, the running one kept); a job whose mode ends before its delivery is cancelled then
(recorded, a miss: its result could not act), which frees its kind.
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pinhop.errors import PinhopError, PlanningError

__all__ = [
    "BUDGETS",
    "JOB_KINDS",
    "LATENCY_MODES",
    "JobRecord",
    "Jobs",
    "Latency",
    "add_latency_arguments",
    "latency_of",
]

JOB_KINDS = (
    "stance_identification",
    "flight_identification",
    "flight_replan",
    "phase_a_replan",
    "phase_b_replan",
)
"""The kinds run as jobs so far: an identification's job is its fit, the gait planned for the
identified robot (:func:`pinhop.plan.plan_gait`, issue 26's whole-cycle kind, not yet apart)
and the controller's parts built on it; at its delivery it starts the within-phase re-plan on
the new robot from the state then. The re-touch choice is still done in its tick."""
LATENCY_MODES = ("none", "budget", "wall")

BUDGETS = {
    "stance_identification": 9.0,
    "flight_identification": 6.0,
    "flight_replan": 20.0,
    "phase_a_replan": 15.0,
    "phase_b_replan": 1.0,
}
"""[s] each kind's declared latency in ``budget`` mode: the p99 of its wall time on this
machine (2 cores, lightly loaded), rounded up, over the first 5 trials of each of the
campaign's model, terrain and push categories, 3 cycles each (``python3 benchmarks/jobs.py
--trials 5``): 15 stance and 15 flight identifications (median 2 ms and 4 ms where the model
explains the record, 2.0-8.6 s and 1.7-5.8 s where a gait is planned for the identified
robot), 7 flight re-plans (median 1.2 s, max 19.6 s), 21 phase A re-plans (median 0.29 s, max
15.0 s), 9 phase B re-plans (median 0.55 s, max 0.95 s). The largest include building an NLP
for a new robot or new margins (seconds each). They are far above issue 26's targets (20 ms
within a phase): with them most results are delivered after the phase they serve."""


@dataclass(frozen=True)
class Latency:
    """How long each job takes on the simulated clock (module docstring).

    Attributes:
        mode: one of :data:`LATENCY_MODES`.
        factor: ``wall`` mode: the onboard computer's slowness against this machine's.
        budgets: ``budget`` mode's latency per kind [s] (default :data:`BUDGETS`).
    """

    mode: str = "none"
    factor: float = 1.0
    budgets: dict[str, float] = field(default_factory=lambda: dict(BUDGETS))

    def __post_init__(self) -> None:
        if self.mode not in LATENCY_MODES:
            raise PlanningError(
                f"latency mode {self.mode!r}, expected one of {LATENCY_MODES}",
                name="mode", value=self.mode, expected=f"one of {LATENCY_MODES}",
            )  # fmt: skip
        if not (math.isfinite(self.factor) and self.factor > 0):
            raise PlanningError(
                f"compute factor {self.factor!r}, expected a finite value > 0",
                name="factor", value=self.factor, expected="a finite value > 0",
            )  # fmt: skip
        bad = {
            kind: self.budgets.get(kind)
            for kind in JOB_KINDS
            if not (isinstance(self.budgets.get(kind), (int, float)) and self.budgets[kind] >= 0)
        }
        if bad:
            raise PlanningError(
                f"budgets {bad}, expected a latency >= 0 [s] for every kind of {JOB_KINDS}",
                name="budgets", value=self.budgets, expected=f"a latency >= 0 for {JOB_KINDS}",
            )  # fmt: skip

    def of(self, kind: str, wall: float) -> float:
        """The latency [s] of a job of ``kind`` that took ``wall`` [s] on this machine."""
        if self.mode == "none":
            return 0.0
        if self.mode == "budget":
            return self.budgets[kind]
        return self.factor * wall


@dataclass
class JobRecord:
    """One job: its kind, start, delivery tick, charged latency and measured wall time [s],
    and its outcome: "applied", "unchanged" (its result kept what the controller had: a model
    the record explains, a re-plan that failed, with its miss), "failed" (its work raised, a
    miss), "cancelled" (its mode ended before its delivery; ``t_delivered`` the tick it would
    have come at), "skipped" (triggered while one of its kind ran) or "overrun" (wall mode:
    over its budget, applied)."""

    kind: str
    t_start: float
    t_delivered: float
    latency: float
    wall: float
    outcome: str = "pending"


Now = tuple[float, np.ndarray, np.ndarray]
"""(t [s], q, v): the tick a job's result is delivered at, with what the controller measured."""


@dataclass
class _Pending:
    record: JobRecord
    mode: str
    result: Any
    apply: Callable[[Any, Now], bool]
    failure: PinhopError | None = None


class Jobs:
    """The controller's jobs in flight, delivered at the ticks ``k dt`` (k integer).

    Args:
        latency: the latency mode.
        dt: the tick [s].
        miss: records a miss at t [s] (the controller's).
    """

    def __init__(self, latency: Latency, dt: float, miss: Callable[[float, str], None]) -> None:
        self.latency, self.dt, self._miss = latency, dt, miss
        self.records: list[JobRecord] = []
        self._pending: dict[str, _Pending] = {}
        self.next_delivery = math.inf  # [s] the earliest delivery tick pending

    def start(
        self,
        kind: str,
        now: Now,
        mode: str,
        work: Callable[[], Any],
        apply: Callable[[Any, Now], bool],
    ) -> None:
        """Start a job of ``kind`` from what was measured ``now`` serving ``mode``: ``work()``
        computes its result now, ``apply(result, then)`` acts on it at the delivery tick
        ``then`` (True: the result changed something), at once with latency ``none``. A work
        that raises a pinhop error is a failed job, known (a miss) at its delivery tick."""
        t = now[0]
        if kind in self._pending:
            self.records.append(JobRecord(kind, t, t, 0.0, 0.0, "skipped"))
            return
        begin = time.perf_counter()
        try:
            result, failure = work(), None
        except PinhopError as error:  # a job that fails leaves the fast loop running
            result, failure = None, error
        wall = time.perf_counter() - begin
        latency = self.latency.of(kind, wall)
        delivered = t if latency == 0.0 else self.dt * math.ceil((t + latency) / self.dt - 1e-9)
        record = JobRecord(kind, t, delivered, latency, wall)
        self.records.append(record)
        pending = _Pending(record, mode, result, apply, failure)
        if latency == 0.0:
            self._deliver(pending, now)
            return
        self._pending[kind] = pending
        self.next_delivery = min(self.next_delivery, delivered)

    def cancel(self, t: float, mode: str) -> None:
        """Entering ``mode`` at t [s]: cancel every job that serves another mode."""
        for kind, pending in list(self._pending.items()):
            if pending.mode != mode:
                del self._pending[kind]
                pending.record.outcome = "cancelled"
                self._miss(t, f"{kind} cancelled: its {pending.mode} ended before its delivery")
        self._reschedule()

    def deliver(self, now: Now) -> None:
        """Apply every job due at or before the tick ``now``."""
        t = now[0]
        if t < self.next_delivery - 1e-12:
            return
        for kind, pending in list(self._pending.items()):
            if pending.record.t_delivered <= t + 1e-12:
                del self._pending[kind]
                self._deliver(pending, now)
        self._reschedule()

    def _reschedule(self) -> None:
        self.next_delivery = min(
            (p.record.t_delivered for p in self._pending.values()), default=math.inf
        )

    def _deliver(self, pending: _Pending, now: Now) -> None:
        record, t = pending.record, pending.record.t_delivered
        if pending.failure is not None:
            record.outcome = "failed"
            self._miss(t, f"{record.kind} failed: {pending.failure}")
            return
        record.outcome = "applied" if pending.apply(pending.result, now) else "unchanged"
        budget = self.latency.budgets[record.kind]
        if self.latency.mode == "wall" and record.wall > budget:
            record.outcome = "overrun" if record.outcome == "applied" else record.outcome
            self._miss(t, f"{record.kind} took {record.wall:.3f} s, over its {budget} s budget")


def add_latency_arguments(parser: argparse.ArgumentParser) -> None:
    """``--latency MODE`` and ``--compute-factor F`` (:class:`Latency`) on a command line."""
    parser.add_argument(
        "--latency",
        choices=LATENCY_MODES,
        default="none",
        help="how long the controller's re-plans and fits take on the simulated clock: none "
        "(at once, the default of this first step), budget (each kind's declared budget, "
        "pinhop.gait.jobs.BUDGETS) or wall (its measured wall time times --compute-factor)",
    )
    parser.add_argument(
        "--compute-factor",
        type=float,
        default=1.0,
        metavar="F",
        help="--latency wall: the onboard computer is F times slower than this one (default 1)",
    )


def latency_of(args: argparse.Namespace) -> Latency:
    """The :class:`Latency` of :func:`add_latency_arguments`' parsed arguments."""
    return Latency(args.latency, args.compute_factor)
