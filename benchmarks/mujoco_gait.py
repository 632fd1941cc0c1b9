"""The nominal gait on MuJoCo's plant: tracking per cycle, foot creep, MuJoCo's contact force
beside Pinocchio's lambda at the same states.

Run: ``python benchmarks/mujoco_gait.py [--cycles N] [--compare]``. The controllers and the plan
are pinhop's on the default robot (the model); the plant is MuJoCo's model of the same robot
(:mod:`pinhop.sim.mujoco.mjcf`: soft contact, elliptic cone at mu = 1, 0.5 ms implicitfast steps),
the controller ticked at 1 kHz (:func:`pinhop.sim.mujoco.plant.simulate_mujoco`). Prints, per cycle,
how it ended, the advance, the flight time, the lift-off direction and momentum errors and the
touchdown posture error against the plan; the foot's creep in each stance; the gap between
MuJoCo's contact force and Pinocchio's pinned lambda (eq. (6)) at the same (q, v, tau) in stance
(:func:`pinhop.sim.mujoco.diagnostics.stance_forces`: from 25 ms and from 100 ms after each stance's
start, the release steps left out), and the wall time. ``--compare`` runs pinhop's own plant
too (the same table).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pinhop import load_acrobot
from pinhop.gait import GaitResult, run_gait
from pinhop.plan import GaitCommand, plan_gait
from pinhop.sim.mujoco.diagnostics import foot_creep, stance_forces
from pinhop.sim.mujoco.plant import simulate_mujoco
from pinhop.sim.simulate import simulate
from pinhop.world import World


def _table(result: GaitResult) -> None:
    print(
        "cycle outcome  advance[m] flight[s] liftoff_dir_err[deg] L_err[%] "
        "touchdown_err(th1, th2)[deg] misses"
    )
    for c in result.cycles:
        print(
            f"{c.index:5d} {c.outcome:8s} {c.advance:10.4f} {c.flight_time:9.4f} "
            f"{c.liftoff_direction_error:+20.3f} {100 * c.momentum_error_relative:+8.2f} "
            f"({c.touchdown_error[0]:+7.3f}, {c.touchdown_error[1]:+7.3f}) {len(c.misses):13d}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=int, default=10, help="gait cycles (default 10)")
    parser.add_argument("--compare", action="store_true", help="pinhop's own plant too")
    args = parser.parse_args()
    robot = load_acrobot()
    plan = plan_gait(robot, GaitCommand())
    world = World(mu=1.0)
    plants = {"MuJoCo": simulate_mujoco, **({"pinhop": simulate} if args.compare else {})}
    for name, simulator in plants.items():
        start = time.perf_counter()
        result = run_gait(robot, plan, args.cycles, world=world, simulator=simulator)
        wall = time.perf_counter() - start
        print(
            f"\n{name}'s plant, {args.cycles} cycles: ended {result.ended!r} at "
            f"t = {result.trajectory.t_end:.3f} s; wall {wall:.1f} s "
            f"(real-time factor {result.trajectory.t_end / wall:.2f})"
        )
        _table(result)
        if simulator is not simulate_mujoco:
            continue
        creep = foot_creep(result.trajectory)
        drifts = np.array([c.drift for c in creep]) * 1e6
        excursions = np.array([c.excursion for c in creep]) * 1e6
        print(
            f"foot creep over {len(creep)} stances: drift {drifts.min():+.1f} .. "
            f"{drifts.max():+.1f} um, largest excursion {excursions.max():.1f} um"
        )
        for settle in (0.025, 0.1):
            forces = stance_forces(robot, result.trajectory, settle)
            worst, rms = forces.gap(robot.weight)
            k = int(np.argmax(np.abs(forces.mujoco - forces.pinocchio).max(axis=1)))
            print(
                f"MuJoCo lam vs Pinocchio lam at the same (q, v, tau), {forces.t.size} stance "
                f"samples from {1e3 * settle:.0f} ms after each stance's start: max |gap| "
                f"(x, z) = ({100 * worst[0]:.3f}, {100 * worst[1]:.3f}) % of the weight, rms "
                f"({100 * rms[0]:.4f}, {100 * rms[1]:.4f}) %; the largest at t = "
                f"{forces.t[k]:.4f} s: MuJoCo {np.round(forces.mujoco[k], 3)} N, Pinocchio "
                f"{np.round(forces.pinocchio[k], 3)} N"
            )


if __name__ == "__main__":
    main()
