"""What the contact law alone decides of the campaign's pushes in stance (issue 11, category b).

Run: ``python benchmarks/push_bound.py [N]``. Draws N pushes per stance phase as the campaign
does (:mod:`pinhop.campaign.disturbances`: size uniform in [0, PUSH_MAX] N s, direction uniform in
the plane, time uniform in the phase), applies each to the nominal plan's state at that time with
the impact law of :func:`pinhop.push.push_response` on the plan's mu, and prints the fractions
that slip at the push itself (the contact impulse outside the cone: no controller acts before
it), that release the foot (an unplanned flight follows) and that the foot holds, and the
largest fraction of 10-cycle push trials that could survive the slips alone (one push per cycle
in phases B, F, A in turn; a push in flight never slips at the push).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from pinhop import default_cache_dir, load_acrobot
from pinhop.campaign.disturbances import PUSH_MAX, PUSH_PHASES
from pinhop.plan import GaitCommand, plan_gait
from pinhop.push import push_response


def main(count: int) -> None:
    robot = load_acrobot()
    plan = plan_gait(robot, GaitCommand(), cache_dir=default_cache_dir())
    rng = np.random.default_rng(1)
    mu = plan.command.mu
    slip_rate = {}
    for phase in ("B", "A"):
        slips = releases = big = big_slips = 0
        for _ in range(count):
            x = plan.state(phase, rng.uniform(0.0, plan.durations[phase]))
            size, angle = rng.uniform(0.0, PUSH_MAX), rng.uniform(-math.pi, math.pi)
            impulse = size * np.array([math.cos(angle), math.sin(angle)])
            q, v = np.array([0.0, 0.0, x[0], x[1]]), np.array([0.0, 0.0, x[2], x[3]])
            response = push_response(robot, q, v, impulse, "stance", mu)
            assert response.check is not None  # a stance push is checked
            slip = not response.released and response.check.slips
            slips += slip
            releases += response.released
            big += size > 0.4
            big_slips += slip and size > 0.4
        slip_rate[phase] = slips / count
        print(
            f"phase {phase}: {count} pushes, slip at the push {slips / count:.3f}, "
            f"release the foot {releases / count:.3f}, held {1 - (slips + releases) / count:.3f}; "
            f"slip among those above 0.4 N s {big_slips / max(big, 1):.3f}"
        )
    phases = [PUSH_PHASES[k % len(PUSH_PHASES)] for k in range(10)]
    bound = math.prod(1.0 - slip_rate.get(p, 0.0) for p in phases)
    print(f"a 10-cycle push trial survives the slips at its pushes at most {bound:.3f} of the time")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 4000)
