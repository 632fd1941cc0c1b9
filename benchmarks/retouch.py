"""Cost of the unplanned flight's tick (pinhop.control.retouch): the elbow's choice of torque
for the predicted re-touchdown, in the closed loop of released campaign pushes.

Run: ``python benchmarks/retouch.py [K ...]``. For each phase-B push K of the campaign's push
seeds (``category_seeds(0, 40)["push"]``, default 2, 17, 27, 33: pushes that release the foot)
it runs two gait cycles and prints, per push, the unplanned flight's ticks: how many took the
hold's one prediction and how many the candidates' (len(CANDIDATES) * len(DURATIONS) more),
and the median and largest wall time of a tick [ms] on this machine (Python, one core).
"""

from __future__ import annotations

import statistics
import sys
import time

from pinhop import default_cache_dir, load_acrobot
from pinhop.campaign.disturbances import category_seeds, sample_trial
from pinhop.control.retouch import RetouchChooser
from pinhop.gait import run_gait
from pinhop.plan import GaitCommand, plan_gait
from pinhop.push import Push


def main(indices: list[int]) -> None:
    robot = load_acrobot()
    plan = plan_gait(robot, GaitCommand(), cache_dir=default_cache_dir())
    seeds = category_seeds(0, 40)["push"]
    ticks: list[tuple[float, bool]] = []
    choose = RetouchChooser.torque

    def timed(self, q, v, angle, rate, ground):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        tau = choose(self, q, v, angle, rate, ground)
        held = tau == self.hold(q, v, angle, rate)
        ticks.append((time.perf_counter() - start, held))
        return tau

    RetouchChooser.torque = timed  # type: ignore[method-assign]
    for k in indices:
        t, p_x, p_z, _ = sample_trial("push", seeds[k], 3, plan, robot.params).pushes[0]
        ticks.clear()
        result = run_gait(robot, plan, 2, cycle_pushes=[[Push(t, (p_x, p_z))]])
        if not ticks:
            print(f"k={k:2d}: no tick in an unplanned flight ({result.ended})")
            continue
        walls = [1e3 * w for w, _ in ticks]
        held = sum(h for _, h in ticks)
        print(
            f"k={k:2d}: {len(ticks)} ticks ({held} kept the hold), tick median "
            f"{statistics.median(walls):.1f} ms, max {max(walls):.1f} ms, total "
            f"{sum(walls):.0f} ms; ended {result.ended}"
        )


if __name__ == "__main__":
    main([int(a) for a in sys.argv[1:]] or [2, 17, 27, 33])
