"""The robustness campaign (issue 11): N trials per disturbance category, each M gait cycles,
run serially or as Dask tasks, summed up per category.

A trial (:func:`run_trial`) runs the gait plan on the plant of its :class:`~pinhop.disturbances.
TrialSpec` (the nominal robot, or the model-error one) in the spec's world, with its pushes;
the controllers always run on the nominal model and the planner's mu. It *survives* when it runs
all its cycles (``GaitResult.ended == "cycles"``), every cycle advances at least half the
commanded step, and no cycle lasts more than twice the planned cycle time. A trial whose
simulation raises one of pinhop's errors (:class:`~pinhop.errors.PinhopError`: the event cap,
a non-finite state, a controller's non-finite torque, ...) has failed: ``ended`` is "error" and
``reason`` names the error, so the campaign counts it instead of losing it (and, on Dask, the
rest of the campaign with it); any other exception is a programming error and raises.

Executors: serial (``client=None``), or a ``dask.distributed`` client (:func:`dask_client`: a
LocalCluster on this machine, one thread per worker and BLAS threads 1, no dashboard; or a
scheduler's address). Each task gets the plan as JSON, so no worker re-plans.

Outputs (:func:`write_outputs`): ``robustness.json`` (the table, every trial, every push),
``robustness.csv`` (one row per category) and ``robustness.png`` (survival by category and by
disturbance size). :func:`replay` re-runs one trial from its category and seed;
:func:`campaign_main` is the command line (``pinhop robustness``).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import re
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.disturbances import (
    CATEGORIES,
    MU_LOW,
    PUSH_MAX,
    STEP_MAX,
    TrialSpec,
    category_seeds,
    sample_trial,
)
from pinhop.errors import PinhopError, PlanningError
from pinhop.gait import GaitResult, run_gait
from pinhop.model import Acrobot, load_acrobot
from pinhop.plan import GaitCommand, GaitPlan, plan_gait
from pinhop.push import Push

__all__ = [
    "COLUMNS",
    "Campaign",
    "TrialResult",
    "campaign_main",
    "campaign_specs",
    "dask_client",
    "format_table",
    "replay",
    "run_campaign",
    "run_trial",
    "survival",
    "write_outputs",
]

COLUMNS = (
    "category",
    "trials",
    "survived",
    "cycles_completed",
    "worst_liftoff_direction_error_deg",
    "worst_momentum_error_relative",
    "worst_touchdown_error_deg",
    "lambda_z_min_N",
    "friction_ratio_max",
)
_BLAS_ENV = {name: "1" for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
_SIZE_AXES = {  # the x axis of each category's survival-by-size panel: label, full range
    "model": ("largest |deviation| / its bound", 1.0),
    "push": ("push [N s] (each push: did its cycle pass?)", PUSH_MAX),
    "terrain": ("largest step [m]", STEP_MAX),
    "friction": ("1 - mu / mu_plan", 1.0 - MU_LOW),
}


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
        misses: number of controller misses recorded.
        push_survived: per push, whether its cycle passed the survival rule (None: the run
            ended before the push's cycle, the push was never applied; after an error, the
            cycles before the one that raised, whose metrics are lost with the run).
        wall: wall time of the trial [s].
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
    push_survived: list[bool | None] = field(default_factory=list)
    wall: float = math.nan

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


def _trial_run(
    spec: TrialSpec, plan: GaitPlan, nominal: Acrobot, progress: Callable[[str], None] | None
) -> GaitResult:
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


def run_trial(spec: TrialSpec, plan: GaitPlan | str) -> TrialResult:
    """Run one trial (module docstring); ``plan`` may be a plan or its JSON text (a Dask
    task's: :meth:`GaitPlan.to_json` dumped)."""
    plan = plan if isinstance(plan, GaitPlan) else GaitPlan.from_json(json.loads(plan))
    start = time.perf_counter()
    reached = _Reached()
    try:
        result = _trial_run(spec, plan, load_acrobot(), reached)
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
        push_survived=pushed,
        wall=time.perf_counter() - start,
    )


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, n_workers: int | None = None) -> Iterator[Any]:
    """A ``dask.distributed`` client, closed (with its LocalCluster) on exit.

    Args:
        scheduler: a scheduler's address (e.g. ``tcp://10.0.0.1:8786``); None starts a
            LocalCluster on this machine: ``n_workers`` processes (default the CPU count), one
            thread each, BLAS threads 1, no dashboard.
        n_workers: workers of the LocalCluster (>= 1).
    """
    from distributed import Client, LocalCluster

    if scheduler is not None:
        with Client(scheduler) as client:
            yield client
        return
    n_workers = n_workers or os.cpu_count() or 1
    if not (isinstance(n_workers, int) and n_workers >= 1):
        raise PlanningError(f"n_workers={n_workers!r}, expected an integer >= 1")
    with (
        LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            # the scheduler's HTTP routes (health, metrics; no dashboard) on a free port, not
            # on 8787, which another cluster on this machine may hold
            scheduler_kwargs={"dashboard_address": ":0"},
            env=dict(_BLAS_ENV),
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


@dataclass
class Campaign:
    """A finished campaign: its trials and the per-category table.

    Attributes:
        trials: every trial's result, in the order of the specs.
        cycles: cycles per trial.
        seed: the campaign's seed (None: specs made by hand).
        wall: wall time [s].
        executor: "serial" or the Dask scheduler's address.
    """

    trials: list[TrialResult]
    cycles: int
    seed: int | None
    wall: float
    executor: str

    def table(self) -> list[dict[str, Any]]:
        """One row per category (:data:`COLUMNS`)."""
        rows = []
        for name in dict.fromkeys(t.spec.category for t in self.trials):
            runs = [t for t in self.trials if t.spec.category == name]
            rows.append(
                {
                    "category": name,
                    "trials": len(runs),
                    "survived": sum(t.survived for t in runs),
                    "cycles_completed": sum(t.cycles_completed for t in runs),
                    "worst_liftoff_direction_error_deg": _worst(
                        [t.liftoff_direction_error for t in runs], np.max
                    ),
                    "worst_momentum_error_relative": _worst(
                        [t.momentum_error for t in runs], np.max
                    ),
                    "worst_touchdown_error_deg": _worst([t.touchdown_error for t in runs], np.max),
                    "lambda_z_min_N": _worst([t.lambda_z_min for t in runs], np.min),
                    "friction_ratio_max": _worst([t.friction_ratio_max for t in runs], np.max),
                }
            )
        return rows

    def pushes(self) -> list[dict[str, Any]]:
        """Every push applied (its cycle was reached): its trial's seed, cycle, phase, size
        [N s] and whether its cycle passed."""
        out = []
        for t in self.trials:
            for k, (time_, px, pz, phase) in enumerate(t.spec.pushes):
                if t.push_survived[k] is None:
                    continue
                out.append(
                    {
                        "seed": t.spec.seed,
                        "cycle": k,
                        "phase": phase,
                        "t": time_,
                        "size": math.hypot(px, pz),
                        "survived": t.push_survived[k],
                    }
                )
        return out

    def to_json(self) -> dict[str, Any]:
        pushes = self.pushes()
        large = [p for p in pushes if p["size"] > 0.4]
        return {
            "cycles": self.cycles,
            "seed": self.seed,
            "wall": self.wall,
            "executor": self.executor,
            "table": [{k: _finite(v) for k, v in row.items()} for row in self.table()],
            "pushes_above_0.4_survived": [sum(p["survived"] for p in large), len(large)],
            "trials": [t.to_json() for t in self.trials],
            "pushes": pushes,
        }


def campaign_specs(
    plan: GaitPlan,
    trials: int,
    cycles: int,
    categories: Sequence[str] = CATEGORIES,
    seed: int = 0,
) -> list[TrialSpec]:
    """The campaign's trials: ``trials`` per category, drawn from ``seed``, in turn across the
    categories (trial 0 of each, then trial 1 of each, ...), so that a campaign cut short has
    run about as many trials of each.

    Args:
        plan: the gait plan (for the nominal robot, :func:`pinhop.load_acrobot`).
        trials: trials per category (>= 1).
        cycles: cycles per trial (>= 1).
        categories: which of :data:`~pinhop.disturbances.CATEGORIES`.
        seed: the campaign's seed (:func:`~pinhop.disturbances.category_seeds`).

    Raises:
        PlanningError: an unknown category, or counts out of range.
    """
    unknown = [c for c in categories if c not in CATEGORIES]
    if unknown or not categories:
        raise PlanningError(f"categories={list(categories)!r}, expected some of {CATEGORIES}")
    nominal = load_acrobot().params
    seeds = category_seeds(seed, trials)
    return [
        sample_trial(c, seeds[c][k], cycles, plan, nominal)
        for k in range(trials)
        for c in categories
    ]


def run_campaign(
    plan: GaitPlan,
    specs: Sequence[TrialSpec],
    *,
    seed: int | None = None,
    client: Any = None,
    progress: Callable[[str], None] | None = None,
) -> Campaign:
    """Run the trials ``specs`` (:func:`campaign_specs`, and any made by hand).

    Args:
        plan: the gait plan (for the nominal robot, :func:`pinhop.load_acrobot`).
        specs: the trials.
        seed: the campaign's seed the specs were drawn from (recorded only).
        client: a ``distributed.Client`` (:func:`dask_client`); None runs serially here.
        progress: called with one line per finished trial.
    """
    if not specs:
        raise PlanningError("specs=[], expected at least one trial")
    cycles = max(spec.cycles for spec in specs)
    say = progress or (lambda line: None)
    start = time.perf_counter()
    results: dict[int, TrialResult] = {}

    def report(index: int, result: TrialResult) -> None:
        results[index] = result
        verdict = "survived" if result.survived else f"failed ({result.reason})"
        say(
            f"[{len(results)}/{len(specs)}] {result.spec.category} seed={result.spec.seed} "
            f"size={result.spec.size:.3g}: {verdict}, "
            f"{result.cycles_completed}/{result.spec.cycles} cycles, "
            f"{result.wall:.1f} s"
        )

    if client is None:
        executor = "serial"
        for index, spec in enumerate(specs):
            report(index, run_trial(spec, plan))
    else:
        from distributed import as_completed

        executor = str(client.scheduler.address)
        [plan_data] = client.scatter([json.dumps(plan.to_json())], broadcast=True)
        futures = {
            client.submit(run_trial, spec, plan_data, pure=False): index
            for index, spec in enumerate(specs)
        }
        for future in as_completed(futures):
            report(futures[future], future.result())
    ordered = [results[i] for i in range(len(specs))]
    return Campaign(ordered, cycles, seed, time.perf_counter() - start, executor)


def write_outputs(campaign: Campaign, out: str | Path) -> dict[str, Path]:
    """Write ``robustness.json``, ``robustness.csv`` and ``robustness.png`` into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out / "robustness.json",
        "csv": out / "robustness.csv",
        "figure": out / "robustness.png",
    }
    paths["json"].write_text(json.dumps(campaign.to_json(), indent=1))
    with paths["csv"].open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(campaign.table())
    _figure(campaign).savefig(paths["figure"], dpi=120)
    return paths


def _figure(campaign: Campaign) -> Any:
    """Survival by category (bars) and, per category, by disturbance size (5 bins)."""
    from matplotlib.figure import Figure

    table = campaign.table()
    figure = Figure(figsize=(4 + 3 * len(table), 3.6), layout="constrained")
    axes = figure.subplots(1, 1 + len(table), squeeze=False)[0]
    names = [row["category"] for row in table]
    rates = [row["survived"] / row["trials"] for row in table]
    axes[0].bar(names, rates, color="tab:blue")
    for k, row in enumerate(table):
        axes[0].text(k, rates[k], f"{row['survived']}/{row['trials']}", ha="center", va="bottom")
    axes[0].set_ylim(0, 1.1)
    axes[0].set_ylabel("survived")
    axes[0].set_title(f"{campaign.cycles} cycles per trial")
    for ax, name in zip(axes[1:], names, strict=True):
        if name == "push":
            points = [(p["size"], p["survived"]) for p in campaign.pushes()]
        else:
            points = [(t.spec.size, t.survived) for t in campaign.trials if t.spec.category == name]
        xlabel, full = _SIZE_AXES[name]
        sizes = np.array([p[0] for p in points])
        passed = np.array([p[1] for p in points], dtype=float)
        edges = np.linspace(0.0, max(full, sizes.max()), 6)
        index = np.clip(np.digitize(sizes, edges) - 1, 0, 4)
        centres = 0.5 * (edges[1:] + edges[:-1])
        for b in range(5):
            inside = index == b
            if inside.any():
                ax.bar(centres[b], passed[inside].mean(), width=0.9 * (edges[1] - edges[0]))
                ax.text(centres[b], passed[inside].mean(), f"n={int(inside.sum())}", ha="center")
        ax.set_ylim(0, 1.1)
        ax.set_xlabel(xlabel)
        ax.set_title(name)
    return figure


def replay(
    category: str,
    seed: int,
    cycles: int = 10,
    plan: GaitPlan | None = None,
    cache_dir: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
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

    Returns:
        The spec and the gait result (with its trajectory).
    """
    nominal = load_acrobot()
    plan = plan or plan_gait(nominal, GaitCommand(), cache_dir=cache_dir)
    spec = sample_trial(category, seed, cycles, plan, nominal.params)
    return spec, _trial_run(spec, plan, nominal, progress)


def _parser() -> argparse.ArgumentParser:
    from pinhop.cli import default_cache_dir

    parser = argparse.ArgumentParser(
        prog="pinhop robustness",
        description="Robustness campaign of the nominal gait (issue 11): N trials per category "
        "(model, push, terrain, friction), each M cycles; writes robustness.json, .csv, .png.",
    )
    parser.add_argument("--trials", type=int, default=50, help="trials per category")
    parser.add_argument("--cycles", type=int, default=10, help="cycles per trial")
    parser.add_argument("--out", type=Path, default=Path("robustness"), help="output folder")
    parser.add_argument("--seed", type=int, default=0, help="the campaign's seed")
    parser.add_argument(
        "--categories", nargs="+", default=list(CATEGORIES), choices=CATEGORIES, metavar="NAME"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--scheduler", help="a Dask scheduler's address (default a LocalCluster)")
    group.add_argument("--serial", action="store_true", help="run here, one trial at a time")
    parser.add_argument("--workers", type=int, default=None, help="LocalCluster workers")
    parser.add_argument("--cache", type=Path, default=default_cache_dir(), help="plan cache")
    return parser


def campaign_main(argv: Sequence[str] | None = None) -> int:
    """``pinhop robustness --trials N --cycles M --out DIR [--scheduler ADDRESS] [--serial]``.

    Plans (or loads from ``--cache``) the nominal gait, runs the campaign on a LocalCluster, a
    scheduler or serially, prints a line per finished trial and the table, and writes the
    outputs into ``--out``. Returns the exit code (0).
    """
    args = _parser().parse_args(argv)
    plan = plan_gait(load_acrobot(), GaitCommand(), cache_dir=args.cache, progress=print)
    specs = campaign_specs(plan, args.trials, args.cycles, args.categories, args.seed)
    if args.serial:
        campaign = run_campaign(plan, specs, seed=args.seed, progress=print)
    else:
        with dask_client(args.scheduler, args.workers) as client:
            campaign = run_campaign(plan, specs, seed=args.seed, client=client, progress=print)
    paths = write_outputs(campaign, args.out)
    print(format_table(campaign))
    print(f"wall {campaign.wall:.1f} s ({campaign.executor}); written: {paths['json'].parent}")
    return 0


def format_table(campaign: Campaign) -> str:
    """The per-category table as aligned text."""
    rows = [list(COLUMNS)]
    for row in campaign.table():
        rows.append([_cell(row[c]) for c in COLUMNS])
    widths = [max(len(r[k]) for r in rows) for k in range(len(COLUMNS))]
    return "\n".join("  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)) for r in rows)


def _cell(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
