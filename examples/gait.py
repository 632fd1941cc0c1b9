"""Continuous hopping gait of the acrobot (paper section 5.3, Fig. 10).

Plans one cycle (phase B: the stance from x_eq at rest to a lift-off with direction phi_d and
the exact L_d of the flight, by forward shooting; x_pl; theta_eq), or loads it from the plan
cache, then simulates ``--cycles`` cycles B -> lift-off -> flight -> touchdown -> A in the
real Pinocchio hybrid simulation, each from the state the last one ended in, and writes to ``--out``
(default ``out/``): ``gait.html`` (meshcat animation), Figs. 3-10 as PNG, ``summary.json``
(per-cycle metrics) and ``trajectory.npz``. With ``--viewer`` it also plays the gait in
meshcat's web viewer (the URL is printed).

Usage: python examples/gait.py --cycles 3 --out out/ [--viewer]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pinhop import load_acrobot
from pinhop.cli import default_cache_dir
from pinhop.gait import GaitTargets, plan_cycle, run_gait
from pinhop.report import write_gait_outputs
from pinhop.viz import play_live


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--cycles", type=int, default=3, help="number of cycles")
    parser.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    args = parser.parse_args(argv)

    robot = load_acrobot()
    targets = GaitTargets()  # phi_d 55 deg, theta_td (93, -10) deg, landing rate -2 rad/s
    plan = plan_cycle(robot, targets, cache_dir=default_cache_dir(), progress=print)
    result = run_gait(robot, plan, args.cycles, progress=print)
    for path in write_gait_outputs(robot, result, args.out):
        print(f"wrote {path}")
    if args.viewer:
        play_live(robot, result.trajectory, repeat=None)
    return result.summary()


if __name__ == "__main__":
    main()
