"""One trial of the robustness campaign: the gait run on its plant, world and pushes, judged (it
survives or names why not) and summed up; and :func:`replay`, one trial again from its category
and seed (:mod:`pinhop.campaign`).
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.campaign.disturbances import (
    TrialSpec,
    sample_trial,
)
from pinhop.errors import PinhopError
from pinhop.gait import GaitResult, run_gait
from pinhop.gait.jobs import Latency
from pinhop.plan import GaitCommand, GaitPlan, plan_gait
from pinhop.push import Push
from pinhop.robot.model import Acrobot, load_acrobot

__all__ = ["TrialResult", "replay", "run_trial", "run_trial_gait", "survival"]


@dataclass
class TrialResult:
    """What one trial achieved.

    Attributes:
        spec: the trial's disturbance.
        survived: the survival rule held (module docstring); reason: why not ("" if it did).
        ended: ``GaitResult.ended``, or "error" (the simulation raised; module docstring).
        cycles_completed: cycles that ended "ok".
        liftoff_direction_error: largest |lift-off direction error| over the cycles [deg].
        momentum_error: largest |relative lift-off momentum error| [-].
        touchdown_error: largest |touchdown posture error| of either angle [deg].
        lambda_z_min: smallest lam_z over the cycles' stances [N].
        friction_ratio_max: largest |lam_x| / lam_z [-].
        peak_rate, peak_torque: largest |theta2dot| [rad/s] and |tau| [N m].
        elbow_clearance_min, tip_clearance_min: smallest heights above the ground [m].
        misses: number of controller misses recorded.
        push_survived: per push, whether its cycle passed the survival rule (None: the run
            ended before the push's cycle, the push was never applied; after an error, the
            cycles before the one that raised, whose metrics are lost with the run).
        wall: wall time of the trial [s].
        jobs: the controller's slow jobs (:class:`pinhop.gait.jobs.JobRecord` as dicts).
    """

    spec: TrialSpec
    survived: bool
    reason: str
    ended: str
    cycles_completed: int
    liftoff_direction_error: float
    momentum_error: float
    touchdown_error: float
    lambda_z_min: float
    friction_ratio_max: float
    misses: int
    peak_rate: float = math.nan
    peak_torque: float = math.nan
    elbow_clearance_min: float = math.nan
    tip_clearance_min: float = math.nan
    push_survived: list[bool | None] = field(default_factory=list)
    wall: float = math.nan
    jobs: list[dict[str, Any]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        data = {k: _finite(v) for k, v in vars(self).items() if k != "spec"}
        return {"spec": self.spec.to_json(), **data}


def _finite(value: Any) -> Any:
    """JSON has no nan or inf: None for them."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _worst(values: Sequence[float], pick: Callable[[np.ndarray], float]) -> float:
    finite = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    return float(pick(finite)) if finite.size else math.nan


def survival(result: GaitResult, cycles: int) -> tuple[bool, str, list[bool]]:
    """The survival rule on one run, its reason if it fails, and each cycle's verdict.

    A cycle passes when it ended "ok", advanced >= half the commanded step and lasted at most
    twice the planned cycle time; the run survives when it ran ``cycles`` cycles, ended on the
    cycle count and every cycle passed.
    """
    step = result.plan.command.step
    limit = 2.0 * sum(result.plan.durations.values())
    verdicts, reasons = [], []
    for c in result.cycles:
        duration = c.t_end - c.t_start
        if c.outcome != "ok":
            reasons.append(f"cycle {c.index}: {c.outcome}")
        elif not c.advance >= 0.5 * step:  # nan fails too
            reasons.append(f"cycle {c.index}: advance {c.advance:.3f} m < {0.5 * step:.3f} m")
        elif duration > limit:
            reasons.append(f"cycle {c.index}: lasted {duration:.3f} s > {limit:.3f} s")
        else:
            verdicts.append(True)
            continue
        verdicts.append(False)
    if result.ended != "cycles" and not reasons:
        reasons.append(f"ended: {result.ended}")
    if len(result.cycles) < cycles and not reasons:
        reasons.append(f"ran {len(result.cycles)} of {cycles} cycles")
    return not reasons, "; ".join(reasons[:1]), verdicts


def run_trial_gait(
    spec: TrialSpec,
    plan: GaitPlan,
    nominal: Acrobot,
    progress: Callable[[str], None] | None = None,
    latency: Latency | None = None,
) -> GaitResult:
    """The gait run of a trial (what :func:`run_trial` measures and :func:`replay` returns):
    the plan on the spec's plant (``nominal``, or the model-error robot of ``spec.params``) in
    its world, the controllers on ``nominal``, each push applied in its phase of the actual
    cycle it was drawn for (the draws are on the planned timeline; a prolonged rest delays a
    cycle); ``progress`` and ``latency`` as :func:`pinhop.gait.run_gait`'s."""
    plant = nominal if spec.params is None else load_acrobot(params=spec.params)
    # a push of the planned cycle k in its phase of the actual cycle k (a prolonged rest
    # delays the cycle)
    period = sum(plan.durations.values())
    cycle_pushes: list[list[Push]] = [[] for _ in range(spec.cycles)]
    for push in spec.push_list():
        k = min(max(int(push.t // period), 0), spec.cycles - 1)
        cycle_pushes[k].append(Push(push.t - k * period, push.impulse))
    return run_gait(
        plant,
        plan,
        spec.cycles,
        world=spec.world(),
        model=nominal,
        progress=progress,
        cycle_pushes=cycle_pushes,
        latency=latency,
    )


_CYCLE_LINE = re.compile(r"cycle (\d+)/")  # run_gait's progress lines: "cycle k/N: ..."


class _Reached:
    """The index of the last cycle a run started (from :func:`run_gait`'s progress lines)."""

    def __init__(self) -> None:
        self.cycle = 0

    def __call__(self, line: str) -> None:
        match = _CYCLE_LINE.match(line)
        if match:
            self.cycle = int(match.group(1)) - 1


def _errored(spec: TrialSpec, error: PinhopError, cycle: int, wall: float) -> TrialResult:
    """A trial whose simulation raised in cycle ``cycle`` (module docstring)."""
    pushed = [False if k == cycle else None for k in range(len(spec.pushes))]
    return TrialResult(
        spec=spec,
        survived=False,
        reason=f"cycle {cycle}: {type(error).__name__}: {error}",
        ended="error",
        cycles_completed=cycle,
        liftoff_direction_error=math.nan,
        momentum_error=math.nan,
        touchdown_error=math.nan,
        lambda_z_min=math.nan,
        friction_ratio_max=math.nan,
        misses=0,
        push_survived=pushed,
        wall=wall,
    )


def run_trial(spec: TrialSpec, plan: GaitPlan | str, latency: Latency | None = None) -> TrialResult:
    """Run one trial (module docstring); ``plan`` may be a plan or its JSON text (a Dask
    task's: :meth:`GaitPlan.to_json` dumped); ``latency``: the controller's jobs'
    (:class:`pinhop.gait.jobs.Latency`, default none)."""
    model = load_acrobot()
    plan = plan if isinstance(plan, GaitPlan) else GaitPlan.from_json(json.loads(plan), model)
    start = time.perf_counter()
    reached = _Reached()
    try:
        result = run_trial_gait(spec, plan, model, reached, latency)
    except PinhopError as error:
        return _errored(spec, error, reached.cycle, time.perf_counter() - start)
    survived, reason, verdicts = survival(result, spec.cycles)
    cycles = result.cycles
    pushed = [verdicts[k] if k < len(verdicts) else None for k in range(len(spec.pushes))]
    return TrialResult(
        spec=spec,
        survived=survived,
        reason=reason,
        ended=result.ended,
        cycles_completed=sum(c.outcome == "ok" for c in cycles),
        liftoff_direction_error=_worst([abs(c.liftoff_direction_error) for c in cycles], np.max),
        momentum_error=_worst([abs(c.momentum_error_relative) for c in cycles], np.max),
        touchdown_error=_worst([max(abs(e) for e in c.touchdown_error) for c in cycles], np.max),
        lambda_z_min=_worst([c.lambda_z_min for c in cycles], np.min),
        friction_ratio_max=_worst([c.friction_ratio_max for c in cycles], np.max),
        misses=sum(len(c.misses) for c in cycles),
        peak_rate=_worst([c.peak_rate for c in cycles], np.max),
        peak_torque=_worst([c.peak_torque for c in cycles], np.max),
        elbow_clearance_min=_worst([c.elbow_clearance_min for c in cycles], np.min),
        tip_clearance_min=_worst([c.tip_clearance_min for c in cycles], np.min),
        push_survived=pushed,
        wall=time.perf_counter() - start,
        jobs=[asdict(job) for job in result.jobs],
    )


def replay(
    category: str,
    seed: int,
    cycles: int = 10,
    plan: GaitPlan | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    latency: Latency | None = None,
) -> tuple[TrialSpec, GaitResult]:
    """Re-run one trial of a campaign from its category and seed (the table's ``seed``).

    Args:
        category: the trial's category.
        seed: the trial's seed.
        cycles: the campaign's cycles per trial (the draws depend on it).
        plan: the campaign's plan; default the nominal command planned (or loaded from
            ``cache_dir``).
        cache_dir: the plan cache.
        progress: passed to :func:`pinhop.gait.run_gait`.
        latency: the controller's jobs' latency (:class:`pinhop.gait.jobs.Latency`).

    Returns:
        The spec and the gait result (with its trajectory).
    """
    nominal = load_acrobot()
    plan = plan or plan_gait(nominal, GaitCommand(), cache_dir=cache_dir)
    spec = sample_trial(category, seed, cycles, plan, nominal.params)
    return spec, run_trial_gait(spec, plan, nominal, progress, latency)
