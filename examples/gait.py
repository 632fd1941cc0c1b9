"""The real hopping gait of the acrobot: the whole cycle planned as one trajectory optimisation
and tracked in closed loop on one ground with one friction coefficient (Fig. 10).

Plans the cycle for a command (step per cycle, average speed, mu; the nominal is a 1.0 m step
at 0.3 m/s on mu = 1), or loads it from the plan cache, simulates ``--cycles`` cycles (phase B
from rest at x_eq, the lift-off by torque release, the flight, the touchdown impact, phase A
back to x_eq, the rest) in the Pinocchio hybrid simulation at a 1 kHz control rate, each from
the state the last one ended in, and writes to ``--out`` (default ``out/``): ``gait.html``
(meshcat animation), the figures (PNG), ``summary.json`` and ``trajectory.npz``. With
``--viewer`` it also plays the gait in meshcat's web viewer (the URL is printed).

Usage: python examples/gait.py --cycles 3 --step 1.0 --speed 0.3 --mu 1.0 --out out/ [--viewer]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pinhop import default_cache_dir, load_acrobot
from pinhop.gait import run_gait
from pinhop.gait.report import write_gait_outputs
from pinhop.plan import GaitCommand, plan_gait
from pinhop.viz import play_live
from pinhop.world import World


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--cycles", type=int, default=3, help="number of cycles")
    parser.add_argument("--step", type=float, default=1.0, help="step per cycle [m]")
    parser.add_argument("--speed", type=float, default=0.3, help="average speed [m/s]")
    parser.add_argument("--mu", type=float, default=1.0, help="the ground's friction")
    parser.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    args = parser.parse_args(argv)

    robot = load_acrobot()
    command = GaitCommand(step=args.step, speed=args.speed, mu=args.mu)
    plan = plan_gait(robot, command, cache_dir=default_cache_dir(), progress=print)
    result = run_gait(robot, plan, args.cycles, world=World(mu=args.mu), progress=print)
    for path in write_gait_outputs(robot, result, args.out):
        print(f"wrote {path}")
    if args.viewer:
        play_live(robot, result.trajectory, repeat=None)
    return result.summary()


if __name__ == "__main__":
    main()
