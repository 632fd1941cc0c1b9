"""Cost of the lift-off controller: one stance tick, one hand-over tick, one plan, one re-plan.

Run: ``python benchmarks/liftoff.py``. Prints median wall times on this machine (one core).
"""

from __future__ import annotations

import math
import time

import numpy as np

from pinhop.control.liftoff import LiftoffController
from pinhop.control.liftoff_plan import evaluate_offset, plan_liftoff
from pinhop.model import load_acrobot


def median_us(fun, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fun()
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))


def main() -> None:
    robot = load_acrobot()
    phi_d, theta_td = math.radians(60.0), (math.radians(120.0), math.radians(30.0))
    start = time.perf_counter()
    plan = plan_liftoff(robot, phi_d, theta_td, ds=np.linspace(-0.4, 0.2, 13))
    planning = time.perf_counter() - start
    q0, v0 = plan.arc.start
    controller = LiftoffController(robot, plan, replan=False)
    controller.torque(0.0, q0, v0, "stance")
    stance = median_us(lambda: controller.torque(0.01, q0, v0, "stance"), 2000)
    q_lo, v_lo = plan.liftoff.q, plan.liftoff.v
    controller.torque(0.1, q_lo, v_lo, "flight")  # plans the hand-over path
    flight = median_us(lambda: controller.torque(0.12, q_lo, v_lo, "flight"), 2000)
    one_d = median_us(
        lambda: evaluate_offset(robot, plan.target, plan.d, controller.planner, plan.settings), 3
    )
    rng = np.random.default_rng(1)
    dq = np.concatenate([np.zeros(2), np.radians(rng.uniform(-2.0, 2.0, 2))])
    replanner = LiftoffController(robot, plan, replan=True)
    start = time.perf_counter()
    replanner.start(0.0, q0 + dq, v0)
    replan = time.perf_counter() - start
    print(f"stance tick (stabilised output zeroing, eq. (11)):  {stance:8.1f} us")
    print(f"flight hand-over tick (path tracking, eq. (18)):   {flight:8.1f} us")
    print(f"(13) + U_d at one d:                                {one_d / 1e3:8.1f} ms")
    print(f"plan_liftoff over 13 offsets (with refinement):     {planning:8.2f} s")
    print(f"re-plan of d from a perturbed start (shooting):     {replan:8.2f} s")


if __name__ == "__main__":
    main()
