"""Cost of the lift-off controller: stance ticks, a hand-over tick, one plan, re-plans.

Run: ``python benchmarks/liftoff.py``. Prints median wall times on this machine (one core).
The stance tick of the re-planning controller evaluates the shaped law (one pass of
Pinocchio) and the planned output h_ref(t) (the prediction's dense output, a second pass); the
re-plan (:func:`pinhop.control.liftoff.shape_liftoff`) runs once, at the first stance tick.
"""

from __future__ import annotations

import math
import time

import numpy as np
from timing import median_us

from pinhop.analysis import perturbed_starts
from pinhop.control.liftoff import LiftoffController, predict_liftoff
from pinhop.control.liftoff_plan import evaluate_offset, plan_liftoff
from pinhop.model import load_acrobot


def main() -> None:
    robot = load_acrobot()
    phi_d, theta_td = math.radians(60.0), (math.radians(120.0), math.radians(30.0))
    start = time.perf_counter()
    plan = plan_liftoff(robot, phi_d, theta_td, ds=np.linspace(-0.4, 0.2, 13))
    planning = time.perf_counter() - start
    q0, v0 = plan.arc.start
    baseline = LiftoffController(robot, plan, replan=False)
    baseline.torque(0.0, q0, v0, "stance")
    fixed = median_us(lambda: baseline.torque(0.01, q0, v0, "stance"), 2000)
    q_lo, v_lo = plan.liftoff.q, plan.liftoff.v
    baseline.torque(0.1, q_lo, v_lo, "flight")  # plans the hand-over path
    flight = median_us(lambda: baseline.torque(0.12, q_lo, v_lo, "flight"), 2000)
    one_d = median_us(
        lambda: evaluate_offset(robot, plan.target, plan.d, baseline.planner, plan.settings), 3
    )
    replans, ticks, evaluations = [], [], []
    for q, v in perturbed_starts(*plan.arc.start, count=5):
        controller = LiftoffController(robot, plan)
        start = time.perf_counter()
        controller.start(0.0, q, v)
        replans.append(time.perf_counter() - start)
        evaluations.append(controller.shaping.evaluations)
        ticks.append(median_us(lambda q=q, v=v, c=controller: c.torque(0.03, q, v, "stance"), 500))
    law = controller.shaping.law
    prediction = median_us(lambda: predict_liftoff(robot, law, q, v, 0.0, 0.5), 5)
    print(f"stance tick, fixed-d baseline (outputs module, eq. (11)):   {fixed:8.1f} us")
    print(f"stance tick, shaped law with h_ref tracking (median of 5):  {np.median(ticks):8.1f} us")
    print(f"flight hand-over tick (path tracking, eq. (18)):            {flight:8.1f} us")
    print(f"one predicted stance (shooting evaluation):                 {prediction / 1e3:8.1f} ms")
    print(
        f"re-plan from a perturbed start (5 starts): median {np.median(replans):.2f} s, "
        f"max {max(replans):.2f} s, {int(np.median(evaluations))} predictions (median)"
    )
    print(f"(13) + U_d at one d:                                        {one_d / 1e3:8.1f} ms")
    print(f"plan_liftoff over 13 offsets (with refinement):             {planning:8.2f} s")


if __name__ == "__main__":
    main()
