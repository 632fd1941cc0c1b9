"""The controller's fast tick on the wall clock, its slow jobs' own time not counted (issue 26,
deliverable 3).

    python3 benchmarks/ticks.py [--cycles C]

Runs, serially in one process, the nominal gait and one trial each of the campaign's model,
terrain and push categories (the dump script's seeds by default) for C cycles, times every call
of ``GaitController.torque`` (a tick) with ``time.perf_counter`` and subtracts the wall time of
the jobs it started (:mod:`pinhop.gait.jobs`: their work, timed by the jobs themselves), and
prints per run and over all: the count, median, p99, p99.9 and max [us] per mode, and the ticks
over 1 ms per mode (their count, the first few with their times). The first run in the process
pays for building the re-planners' NLPs inside its jobs, not inside its ticks. Run it with
nothing else on the machine (2 cores here).
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from typing import Any

import numpy as np

from pinhop import load_acrobot
from pinhop.campaign.trials import replay
from pinhop.gait import GaitController, run_gait
from pinhop.plan import GaitCommand, plan_gait
from pinhop.world import World

SEEDS = {"model": 3, "push": 7, "terrain": 3}
LISTED = 5  # ticks over 1 ms listed per mode (the rest counted)


def _timed(ticks: list[tuple[str, float, float]]) -> Any:
    """GaitController.torque timed: each call appends (mode, t, wall [s] minus its jobs')."""
    original = GaitController.torque

    def torque(self: GaitController, t: float, q: Any, v: Any, phase: str) -> float:
        before = sum(job.wall for job in self.jobs.records)
        begin = time.perf_counter()
        tau = original(self, t, q, v, phase)
        wall = time.perf_counter() - begin
        jobs = sum(job.wall for job in self.jobs.records) - before
        ticks.append((self.mode if phase == "stance" else f"{self.mode} (flight)", t, wall - jobs))
        return tau

    return original, torque


def _table(label: str, ticks: list[tuple[str, float, float]]) -> None:
    by_mode: dict[str, list[float]] = defaultdict(list)
    for mode, _, wall in ticks:
        by_mode[mode].append(wall)
    by_mode["all"] = [wall for _, _, wall in ticks]
    print(f"\n{label}: {len(ticks)} ticks [us]")
    print(f"  {'mode':18s} {'count':>7s} {'median':>8s} {'p99':>8s} {'p99.9':>8s} {'max':>9s}")
    for mode, walls in sorted(by_mode.items()):
        w = 1e6 * np.array(walls)
        print(
            f"  {mode:18s} {w.size:7d} {np.median(w):8.1f} {np.percentile(w, 99):8.1f} "
            f"{np.percentile(w, 99.9):8.1f} {w.max():9.1f}"
        )
    slow = [(mode, t, wall) for mode, t, wall in ticks if wall > 1e-3]
    for mode in sorted({mode for mode, _, _ in slow}):
        mine = [(t, wall) for m, t, wall in slow if m == mode]
        shown = ", ".join(f"{t:.3f} s: {1e3 * wall:.2f} ms" for t, wall in mine[:LISTED])
        more = f" and {len(mine) - LISTED} more" if len(mine) > LISTED else ""
        print(f"  over 1 ms in {mode}: {len(mine)} ticks ({shown}{more})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=3)
    args = parser.parse_args()
    robot = load_acrobot()
    plan = plan_gait(robot, GaitCommand())
    ticks: list[tuple[str, float, float]] = []
    everything: list[tuple[str, float, float]] = []
    original, timed = _timed(ticks)
    GaitController.torque = timed  # type: ignore[method-assign]
    try:
        runs = [("nominal", lambda: run_gait(robot, plan, args.cycles, world=World(mu=1.0)))]
        runs += [
            (f"{category} seed={seed}", lambda c=category, s=seed: replay(c, s, args.cycles, plan))
            for category, seed in SEEDS.items()
        ]
        for label, run in runs:
            ticks.clear()
            run()
            _table(label, ticks)
            everything += ticks
    finally:
        GaitController.torque = original  # type: ignore[method-assign]
    _table("all runs", everything)


if __name__ == "__main__":
    main()
