"""The acceptance campaign of issue 11: 50 trials x 10 cycles per category (model error, pushes,
terrain steps, friction) on the nominal command, on a Dask LocalCluster (one worker per CPU).

Run: ``python benchmarks/robustness.py [--out DIR] [--scheduler ADDRESS] [--serial] ...`` (any
option of :func:`pinhop.campaign.campaign_main`; later ones win, e.g. ``--trials 5``). Prints a
line per finished trial, the per-category table and the wall time; writes robustness.json,
robustness.csv and robustness.png into ``--out`` (default ``robustness``). Not run in CI.
"""

from __future__ import annotations

import sys

from pinhop.campaign import campaign_main

if __name__ == "__main__":  # the guard Dask's worker processes need
    defaults = ["--trials", "50", "--cycles", "10", "--out", "robustness"]
    raise SystemExit(campaign_main([*defaults, *sys.argv[1:]]))
