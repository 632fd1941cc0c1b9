"""The campaign's command line, ``pinhop robustness`` (:func:`campaign_main`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from pinhop import default_cache_dir
from pinhop.campaign.disturbances import (
    CATEGORIES,
)
from pinhop.campaign.files import format_table, write_outputs
from pinhop.campaign.runner import campaign_specs, dask_client, run_campaign
from pinhop.gait.jobs import add_latency_arguments, latency_of
from pinhop.plan import GaitCommand, plan_gait
from pinhop.robot.model import load_acrobot

__all__ = ["campaign_main"]


def _parser() -> argparse.ArgumentParser:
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
    add_latency_arguments(parser)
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
    latency = latency_of(args)
    if args.serial:
        campaign = run_campaign(plan, specs, seed=args.seed, progress=print, latency=latency)
    else:
        with dask_client(args.scheduler, args.workers) as client:
            campaign = run_campaign(
                plan, specs, seed=args.seed, client=client, progress=print, latency=latency
            )
    paths = write_outputs(campaign, args.out)
    print(format_table(campaign))
    print(f"wall {campaign.wall:.1f} s ({campaign.executor}); written: {paths['json'].parent}")
    return 0
