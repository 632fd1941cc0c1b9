"""The controller's slow jobs: their wall times per kind over campaign trials, and the trials'
survival under a latency mode (issue 26).

    python3 benchmarks/jobs.py [--trials N] [--cycles C] [--latency none|budget|wall]
                               [--factor F] [--charge S] [--categories model terrain push]

Replays the first N trials of each category of the campaign's draw (seed 0, the README's) for C
cycles under the latency mode (default ``none``: the wall times of today's stopped clock), and
prints one line per trial (its survival, its jobs) and the table per kind: count, wall median,
p99 and max [s], and the budget charged (:data:`pinhop.gait.jobs.BUDGETS`). ``--charge S`` is the
negative control: budget mode with every kind charged S seconds. Wall times are this
machine's: run it with nothing else running (2 cores here), and read them as upper bounds when
it is loaded.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from pinhop.campaign.disturbances import category_seeds
from pinhop.campaign.trials import replay, survival
from pinhop.gait.jobs import JOB_KINDS, LATENCY_MODES, Latency
from pinhop.plan import GaitCommand, plan_gait
from pinhop.robot.model import load_acrobot


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument("--cycles", type=int, default=3)
    parser.add_argument("--latency", choices=LATENCY_MODES, default="none")
    parser.add_argument("--factor", type=float, default=1.0)
    parser.add_argument("--charge", type=float, default=None, help="every kind's budget [s]")
    parser.add_argument("--categories", nargs="+", default=["model", "terrain", "push"])
    args = parser.parse_args()
    latency = Latency(args.latency, args.factor)
    if args.charge is not None:
        latency = Latency("budget", budgets=dict.fromkeys(JOB_KINDS, args.charge))
    plan = plan_gait(load_acrobot(), GaitCommand())
    seeds = category_seeds(0, args.trials)
    walls: dict[str, list[float]] = defaultdict(list)
    survived: dict[str, int] = defaultdict(int)
    start = time.perf_counter()
    for category in args.categories:
        for seed in seeds[category][: args.trials]:
            _, result = replay(category, seed, args.cycles, plan, latency=latency)
            ok, reason, _ = survival(result, args.cycles)
            survived[category] += ok
            jobs = ", ".join(f"{j.kind} {j.wall:.3f} s {j.outcome}" for j in result.jobs)
            print(f"{category} seed={seed}: {'survived' if ok else reason}; jobs: {jobs or '-'}")
            for job in result.jobs:
                if job.outcome != "skipped":
                    walls[job.kind].append(job.wall)
    minutes = (time.perf_counter() - start) / 60
    charged = "" if args.charge is None else f", every kind charged {args.charge} s"
    print(
        f"\nlatency {latency.mode} (factor {args.factor}{charged}), {args.cycles} cycles per trial"
    )
    for category in args.categories:
        print(f"  {category}: {survived[category]}/{args.trials} survived")
    print(f"  {args.trials * len(args.categories) / minutes:.2f} trials per minute")
    print(f"\n  {'kind':16s} {'count':>5s} {'median':>8s} {'p99':>8s} {'max':>8s} {'budget':>8s}")
    for kind, values in sorted(walls.items()):
        w = np.array(values)
        print(
            f"  {kind:16s} {w.size:5d} {np.median(w):8.3f} {np.percentile(w, 99):8.3f} "
            f"{w.max():8.3f} {latency.budgets[kind]:8.3f}"
        )


if __name__ == "__main__":
    main()
