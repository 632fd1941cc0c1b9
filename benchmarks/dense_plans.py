"""Plans that keep their promises between the knots (issue 25): the family's grid planned with
the dense check and its refinement, and the closed loop of its two hardest commands.

Run: ``python benchmarks/dense_plans.py [--closed-loop] [--cycles N]`` (minutes: every command
is planned cold, no plan cache). Prints, per command of the grid (steps 0.5-3.0 m at 0.2,
0.3, 0.5 m/s, hopping in place, a backward step, 0.8 m at 0.25 m/s): whether it planned (or
what binds), the wall time of ``plan_gait``, the intervals (the mesh is not refined: the
refinement turns on constraint points), the constraint points turned on and the rounds, and
the dense margins at 64 samples per interval (twice the planner's density) per constraint
group. With ``--closed-loop``, ``--cycles`` cycles of 3.0 m at 0.2 m/s and 2.5 m at 0.5 m/s
on World(mu=1): the smallest elbow and tip heights above the ground over the whole run (1 ms
samples of the dense output and the log), the largest |lam_x|/lam_z, the smallest lam_z, the
peak |theta2dot| and |tau|, and how the run ended.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pinhop import load_acrobot
from pinhop.errors import PinhopError
from pinhop.gait import run_gait
from pinhop.plan import GaitCommand, PlanCheck, check_plan, plan_gait
from pinhop.world import World

GRID = [
    *((step, speed) for speed in (0.2, 0.3, 0.5) for step in (0.5, 1.0, 1.5, 2.0, 2.5, 3.0)),
    (0.0, None),
    (-0.7, -0.25),
    (0.8, 0.25),
]
HARDEST = (GaitCommand(step=3.0, speed=0.2), GaitCommand(step=2.5, speed=0.5))


def lowest_point(robot, result) -> float:
    """The smallest height of elbow and tip above the ground over the run [m]."""
    trajectory = result.trajectory
    times = np.union1d(trajectory.t, np.arange(trajectory.t[0], trajectory.t[-1], 1e-3))
    q, _ = trajectory.sample(times)
    heights = [
        min(p[1] - result.world.ground.height(p[0]) for p in robot.points(qk)[1:]) for qk in q
    ]
    return float(min(heights))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--closed-loop", action="store_true")
    parser.add_argument("--cycles", type=int, default=10)
    args = parser.parse_args()
    robot = load_acrobot()
    groups = PlanCheck.__dataclass_fields__
    print("command | planned | wall [s] | intervals | points | rounds | " + " | ".join(groups))
    plans = {}
    for step, speed in GRID:
        command = GaitCommand(step=step, speed=speed)
        start = time.perf_counter()
        try:
            plan = plan_gait(robot, command, diagnose=False)
        except PinhopError as exc:
            wall = time.perf_counter() - start
            print(f"{step} m at {speed} | no ({exc}) | {wall:.1f}", flush=True)
            continue
        wall = time.perf_counter() - start
        plans[command] = plan
        dense = check_plan(plan, 64)
        intervals = sum(plan.settings.intervals.values())
        points = sum(plan.solver.get("extra_points", {}).values())
        rounds = plan.solver.get("refinement_rounds")
        margins = " | ".join(f"{getattr(dense, g):+.4g}" for g in groups)
        print(
            f"{step} m at {speed} | yes | {wall:.1f} | {intervals} -> {intervals} | {points} | "
            f"{rounds} | {margins}",
            flush=True,
        )
    if not args.closed_loop:
        return
    for command in HARDEST:
        plan = plans.get(command) or plan_gait(robot, command, diagnose=False)
        start = time.perf_counter()
        result = run_gait(robot, plan, args.cycles, world=World(mu=1.0))
        wall = time.perf_counter() - start
        v = result.trajectory.v[:, 3]
        print(
            f"closed loop {command.step} m at {command.speed} m/s: {len(result.cycles)} cycles, "
            f"ended {result.ended}, lowest elbow/tip {lowest_point(robot, result) * 100:.2f} cm, "
            f"max |lam_x|/lam_z {max(c.friction_ratio_max for c in result.cycles):.3f}, "
            f"min lam_z {min(c.lambda_z_min for c in result.cycles):.2f} N, "
            f"peak |theta2dot| {np.abs(v).max():.2f} rad/s, "
            f"peak |tau| {max(c.peak_torque for c in result.cycles):.1f} N m, "
            f"misses {sum(len(c.misses) for c in result.cycles)}, wall {wall:.0f} s",
            flush=True,
        )


if __name__ == "__main__":
    main()
