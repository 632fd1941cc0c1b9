"""Cost of the lift-off planner and controller: the Fig. 3 sweep, one plan, ticks, re-plans.

Run: ``python benchmarks/liftoff.py``. Prints wall times on this machine (one core; the sweeps
also their CPU time, the figure to compare on a shared machine): the Fig. 3 sweep of (13) over d
in [-0.6, 0.6] m at 1 cm for both momentum rules (with the physical range of d it finds and what
stops each end), the plan on that sweep (d_C), and median times.
The stance tick of the re-planning controller evaluates the shaped law (one pass of
Pinocchio) and the planned output h_ref(t) (the prediction's dense output, a second pass); the
re-plan (:func:`pinhop.paper.liftoff.shaping.shape_liftoff`) runs once, at the first stance tick.
"""

from __future__ import annotations

import math
import time

import numpy as np
from timing import median_us

from pinhop.paper.analysis import liftoff_outcome, perturbed_starts
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import (
    LiftoffPlan,
    LiftoffSettings,
    evaluate_offset,
    physical_ranges,
    plan_liftoff,
)
from pinhop.paper.liftoff.shaping import predict_liftoff
from pinhop.paper.liftoff.zero_dynamics import default_flight_planner
from pinhop.robot.model import Acrobot, load_acrobot
from pinhop.sim.simulate import simulate

SWEEP = np.round(np.arange(-0.6, 0.6 + 1e-9, 0.01), 10)  # [m] the Fig. 3 d-scan


def fig3_sweeps(robot: Acrobot, phi_d: float, theta_td: tuple[float, float]) -> LiftoffPlan:
    """Time the 1 cm d-scan of (13) with each rule, print its physical range; the plan on it."""
    start, cpu = time.perf_counter(), time.process_time()
    plan = plan_liftoff(robot, phi_d, theta_td, ds=SWEEP)
    times = {"exact": (time.perf_counter() - start, time.process_time() - cpu)}
    planner = default_flight_planner(robot, theta_td)
    start, cpu = time.perf_counter(), time.process_time()
    settings = LiftoffSettings(momentum_rule="eq16")
    eq16 = [evaluate_offset(robot, plan.target, float(d), planner, settings) for d in SWEEP]
    times["eq16"] = (time.perf_counter() - start, time.process_time() - cpu)
    for rule, points in (("exact", plan.sweep), ("eq16", eq16)):
        what = "exact L_d, plan_liftoff with the d_C refinement" if rule == "exact" else "(16)"
        wall, busy = times[rule]
        print(f"Fig. 3 sweep, {len(SWEEP)} offsets, {what}: {wall:.2f} s ({busy:.2f} s CPU)")
        for span in physical_ranges(points):
            print(f"  physical x_lo for d in [{span.low:+.2f}, {span.high:+.2f}] m")
            print(f"    below: {span.low_stop}")
            print(f"    above: {span.high_stop}")
        feasible = [p.d for p in points if p.feasible]
        if feasible:
            low, high = min(feasible), max(feasible)
            print(f"  feasible U_d (torque, singular margin) for d in [{low:+.2f}, {high:+.2f}] m")
    print(
        f"  on the sweep: d_C = {plan.d:.4f} m ({plan.limit}), t_f = {plan.t_f:.4f} s, "
        f"L_d = {plan.desired_momentum:.4f} kg m^2/s"
    )
    return plan


def perturbed_distribution(
    robot: Acrobot, plan: LiftoffPlan, phi_d: float, theta_td: tuple[float, float]
) -> None:
    """The lift-off acceptance's 20 seeded perturbed starts (18/20 within 0.5 deg and 2 %),
    the re-planning controller beside the fixed-d_C one (tests/paper/liftoff/test_liftoff.py runs
    the first 5 of them)."""
    start = time.perf_counter()
    hits = {"re-planned": 0, "fixed d_C": 0}
    print("perturbed starts: direction error [deg], L error [%] ('!' not clean)")
    for k, (q0, v0) in enumerate(perturbed_starts(*plan.arc.start)):
        cells = []
        for name, replan in (("re-planned", True), ("fixed d_C", False)):
            controller = LiftoffController(robot, plan, replan=replan)
            trajectory = simulate(
                robot, controller, q0, v0, t_end=0.6, mu=math.inf, stop_after=("touchdown",)
            )
            outcome = liftoff_outcome(robot, trajectory, phi_d, theta_td, controller.planner)
            if outcome is None:
                cells.append(f"{name}: no clean lift-off")
                continue
            direction, momentum, clean = outcome
            hits[name] += clean and abs(direction) < 0.5 and abs(momentum) < 0.02
            cells.append(f"{name}: {direction:+8.3f} {100 * momentum:+7.2f}{'' if clean else ' !'}")
        print(f"  {k:3d}  " + "   ".join(cells))
    print(
        f"  within 0.5 deg and 2 %: re-planned {hits['re-planned']}/20, fixed d_C "
        f"{hits['fixed d_C']}/20 (acceptance: re-planned >= 18/20); "
        f"{time.perf_counter() - start:.0f} s"
    )


def main() -> None:
    robot = load_acrobot()
    phi_d, theta_td = math.radians(60.0), (math.radians(120.0), math.radians(30.0))
    full = fig3_sweeps(robot, phi_d, theta_td)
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
    print(f"d_C on 13 offsets: {plan.d:.4f} m, on the 1 cm sweep: {full.d:.4f} m")
    perturbed_distribution(robot, plan, phi_d, theta_td)


if __name__ == "__main__":
    main()
