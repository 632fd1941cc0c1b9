"""MuJoCo's speed on pinhop's robot: the passive reference and the closed-loop plant.

Run: ``python benchmarks/mujoco_speed.py [--seconds S]``. Prints, on this machine (one core):
- MuJoCo's passive simulation of the robot (the shared MJCF writer, RK4 at 1 ms, ``mj_step`` in
  a Python loop, no controller, started high enough above the ground that no contact acts) as a
  real-time factor and microseconds per step: the reference the speed issue compares the
  closed loop with;
- the closed loop on MuJoCo's plant (:func:`pinhop.sim.mujoco.plant.simulate_mujoco`: the plant's
  implicitfast at 0.5 ms, the balance controller at 1 kHz through the stance QP, the log).

(Not named ``mujoco.py``: a script's folder comes first on ``sys.path``, so that name would
shadow the ``mujoco`` package for every benchmark here.)
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco
import numpy as np

from pinhop import load_acrobot
from pinhop.control.qp.solver import StanceQP
from pinhop.paper.phase_a.controller import BalanceController, equilibrium_theta1
from pinhop.sim.mujoco.diagnostics import passive_speed
from pinhop.sim.mujoco.plant import simulate_mujoco


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time [s]")
    args = parser.parse_args()
    robot = load_acrobot()
    factor, per_step = passive_speed(robot, seconds=args.seconds)
    print(f"MuJoCo {mujoco.__version__}, passive RK4 at 1 ms, {args.seconds:g} s simulated:")
    print(f"  real-time factor {factor:8.1f}, {per_step:6.2f} us per mj_step")

    theta2 = math.radians(-67.8)
    theta_eq = np.array([equilibrium_theta1(robot, theta2), theta2])
    controller = BalanceController(robot, theta_eq, StanceQP(robot, mu=0.9))
    q0 = np.array([0.0, 0.0, *theta_eq])
    seconds = min(args.seconds, 2.0)
    start = time.perf_counter()
    simulate_mujoco(robot, controller, q0, np.zeros(4), seconds, mu=1.0)
    wall = time.perf_counter() - start
    print(f"closed loop on MuJoCo's plant (balance at 1 kHz, 0.5 ms steps), {seconds:g} s:")
    print(f"  real-time factor {seconds / wall:8.1f}, {wall / seconds * 1e3:6.1f} ms per second")


if __name__ == "__main__":
    main()
