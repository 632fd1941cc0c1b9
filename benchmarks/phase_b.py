"""Phase B (section 5.2.1): planning time, controller tick, QP solve time, and the paper's s(t).

Run: ``python benchmarks/phase_b.py``. Prints wall times on this machine (one core). The target
is the stand-in take-off state of ``tests/paper/phase_b/test_phase_b.py`` (h_lo = 0 for phi_d = 60
deg, d = -0.376 m, theta2 = 0.7016 rad, theta2dot = -3.2984 rad/s); ``--liftoff`` also tries the
lift-off plan's U_dC (phi_d = 60 deg, theta_td = (120, 30) deg, our convention).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from pinhop.errors import PlanningError
from pinhop.paper.liftoff.plan import plan_liftoff
from pinhop.paper.liftoff.zero_dynamics import ZeroDynamics
from pinhop.paper.phase_b.controller import PhaseBController
from pinhop.paper.phase_b.plan import plan_phase_b
from pinhop.paper.phase_b.shooting import (
    PAPER_REFERENCE,
    PAPER_T_B,
    TakeoffPoint,
    paper_reference_rate,
)
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate

PHI_D = math.radians(60.0)


def paper_reference() -> None:
    """The printed s(t) against rest and against the paper's theta_eq (its convention)."""
    s = np.polynomial.Polynomial(PAPER_REFERENCE)
    theta_eq = np.radians([70.2, 248.0])  # paper's convention: theta2(ours) = -theta2(paper)
    print(
        f"paper s(t): sdot(-{PAPER_T_B}) = {paper_reference_rate():.2f} rad/s (rest needs 0), "
        f"s(-{PAPER_T_B}) = {s(-PAPER_T_B):.3f} rad vs a theta1eq + theta2eq = "
        f"{2.65 * theta_eq[0] + theta_eq[1]:.3f} rad (a = 2.65), s(0) = {s(0.0):.2f} rad"
    )


def wall_us(fun, calls) -> float:
    """Median wall time of fun(*args) over the argument tuples in ``calls`` [us]."""
    times = []
    for args in calls:
        start = time.perf_counter()
        fun(*args)
        times.append(time.perf_counter() - start)
    return 1e6 * float(np.median(times))


def report_plan(name: str, plan) -> None:
    print(
        f"{name}: J = {plan.cost:.2e} (x_g {plan.com_offset:.1e} m, |thetadot| "
        f"{plan.rate_residual:.1e} rad/s, P {plan.penalty:.1e}), a = {plan.a:.4f}, "
        f"T_b = {plan.t_b:.4f} s, theta_eq = {np.degrees(plan.theta_eq).round(3)} deg, "
        f"{plan.iterations} iterations, {plan.evaluations} evaluations, "
        f"planning {plan.planning_time:.1f} s"
    )
    coefficients = np.array2string(plan.coefficients, precision=4)
    print(f"  s(t) coefficients (t in s, lowest first): {coefficients}")
    print(
        f"  planned min lam_z = {plan.min_normal_force:.3f} N, max |lam_x|/lam_z = "
        f"{plan.max_friction_ratio:.3f}, max |tau| = {np.abs(plan.tau).max():.2f} N m"
    )


def closed_loop(robot, plan) -> None:
    for use_qp in (True, False):
        controller = PhaseBController(robot, plan, use_qp=use_qp)
        start = time.perf_counter()
        traj = simulate(robot, controller, plan.q_eq, np.zeros(4), plan.t_b, mu=1.0)
        wall = time.perf_counter() - start
        q_end, v_end = traj.sample(plan.t_b)
        states = [plan.state(t) for t in np.linspace(-plan.t_b, 0.0, 50)]
        times = np.linspace(0.0, plan.t_b, len(states))
        calls = [(t, q, v, "stance") for t, (q, v) in zip(times, states, strict=True)] * 5
        tick = wall_us(controller.torque, calls)
        label = "QP" if use_qp else "stabilised_torque"
        print(
            f"closed loop ({label}): x_pl error |dtheta| = "
            f"{np.abs(q_end[2:] - plan.q_pl[2:]).max():.1e} rad, |dthetadot| = "
            f"{np.abs(v_end[2:] - plan.v_pl[2:]).max():.1e} rad/s, min lam_z = "
            f"{traj.lam[:, 1].min():.3f} N, max |lam_x|/lam_z = "
            f"{np.max(np.abs(traj.lam[:, 0]) / traj.lam[:, 1]):.3f}; tick {tick:.0f} us, "
            f"simulation {wall:.2f} s"
        )
        if use_qp:
            row = np.array([0.0, 0.0, plan.a, 1.0])
            solve = wall_us(controller.qp.solve, [(q, v, row, 0.0, 0.0) for q, v in states])
            print(
                f"  QP (warm started, with the stance terms): median solve {solve:.0f} us, "
                f"iterations in the closed loop median "
                f"{np.median(controller.qp_iterations):.0f} max {max(controller.qp_iterations)}, "
                f"solver fallbacks {controller.solver_fallbacks}"
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--liftoff", action="store_true", help="also plan to the lift-off U_dC")
    args = parser.parse_args()
    robot = load_acrobot()
    paper_reference()
    zd = ZeroDynamics(robot, -0.376, PHI_D, 1)
    plan = plan_phase_b(robot, TakeoffPoint(*zd.state(0.7016, -3.2984)))
    report_plan("stand-in x_pl", plan)
    closed_loop(robot, plan)
    if args.liftoff:
        liftoff = plan_liftoff(robot, PHI_D, (math.radians(120.0), math.radians(30.0)))
        print(f"lift-off U_dC: d = {liftoff.d:.4f} m, arc u in {liftoff.arc.range} s")
        try:
            report_plan("lift-off U_dC", plan_phase_b(robot, liftoff.arc))
        except PlanningError as exc:
            print(f"lift-off U_dC: {exc}")


if __name__ == "__main__":
    main()
