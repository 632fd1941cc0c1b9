"""The campaign's runner: its trials' specs from one seed, run serially or as Dask tasks
(:func:`dask_client`), summed up per category (:class:`Campaign`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pinhop.campaign.disturbances import (
    CATEGORIES,
    TrialSpec,
    category_seeds,
    sample_trial,
)
from pinhop.campaign.trials import TrialResult, _finite, _worst, run_trial
from pinhop.errors import PlanningError
from pinhop.gait.jobs import Latency
from pinhop.plan import GaitPlan
from pinhop.robot.model import load_acrobot

__all__ = ["CSV_COLUMNS", "Campaign", "campaign_specs", "dask_client", "run_campaign"]

CSV_COLUMNS = (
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
        """One row per category (:data:`CSV_COLUMNS`)."""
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
        categories: which of :data:`~pinhop.campaign.disturbances.CATEGORIES`.
        seed: the campaign's seed (:func:`~pinhop.campaign.disturbances.category_seeds`).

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
    latency: Latency | None = None,
) -> Campaign:
    """Run the trials ``specs`` (:func:`campaign_specs`, and any made by hand).

    Args:
        plan: the gait plan (for the nominal robot, :func:`pinhop.load_acrobot`).
        specs: the trials.
        seed: the campaign's seed the specs were drawn from (recorded only).
        client: a ``distributed.Client`` (:func:`dask_client`); None runs serially here.
        progress: called with one line per finished trial.
        latency: the controller's jobs' latency (:class:`pinhop.gait.jobs.Latency`; default
            none).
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
            report(index, run_trial(spec, plan, latency))
    else:
        from distributed import as_completed

        executor = str(client.scheduler.address)
        [plan_data] = client.scatter([json.dumps(plan.to_json())], broadcast=True)
        futures = {
            client.submit(run_trial, spec, plan_data, latency, pure=False): index
            for index, spec in enumerate(specs)
        }
        for future in as_completed(futures):
            report(futures[future], future.result())
    ordered = [results[i] for i in range(len(specs))]
    return Campaign(ordered, cycles, seed, time.perf_counter() - start, executor)
