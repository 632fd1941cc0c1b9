"""The ``pinhop`` command.

- ``pinhop hop [--step M] [--speed V] [--mu MU] [--planner-mu MU] [--phi-d DEG]
  [--theta-td DEG,DEG] [--cycles N] [--out DIR] [--viewer]`` (also plain ``pinhop [--out DIR]``
  and ``python -m pinhop``): plans the cycle for the command (or loads it from the plan cache;
  the nominal command is a 1.0 m step at 0.3 m/s on mu = 1) and simulates that many cycles on a
  flat ground with the one friction coefficient ``--mu`` (the planner assumes ``--planner-mu``,
  default the same), printing a line per phase and cycle, and writes ``gait.html`` (meshcat
  animation), the figures (PNG), ``trajectory.npz`` and ``summary.json`` to DIR (default
  ``out/``).
- ``pinhop plan [command options] [--save FILE] [--load FILE]``: plans one cycle (or reads a
  saved one) and prints what it reports.
- ``pinhop robustness --trials N --cycles M --out DIR [--scheduler ADDRESS] [--serial]``: the
  robustness campaign of :mod:`pinhop.campaign` (model error, pushes, steps, friction).
- ``pinhop demo [--out DIR]``: a passive drop that touches down, rocks on its foot and falls
  over; prints the hybrid events and writes ``demo_com.png`` and ``demo.html``.

Angles on the command line are in degrees, in pinhop's convention (theta2 counter-clockwise;
the paper's theta_td = (120, -30) deg is ours (120, 30)).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pinhop.errors import PinhopError

if TYPE_CHECKING:
    from pinhop.plan import GaitCommand

__all__ = ["default_cache_dir", "main", "run_demo", "run_hop", "run_plan"]


class _Passive:
    """Zero elbow torque in every phase."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


def default_cache_dir() -> Path:
    """Where plans are cached: ``$XDG_CACHE_HOME/pinhop`` or ``~/.cache/pinhop``."""
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "pinhop"


def run_demo(out: Path) -> Path:
    """Passive drop-and-fall: simulate, print the events, plot the CoM. Returns the PNG path."""
    from matplotlib.figure import Figure

    from pinhop.figures import plot_com_path, plot_frames, save_figure
    from pinhop.model import load_acrobot
    from pinhop.simulate import simulate
    from pinhop.viz import write_trajectory_html

    robot = load_acrobot()
    q0 = np.array([0.0, 0.3, 1.3, 1.0])
    v0 = np.array([0.3, 0.0, 0.5, 0.0])
    print(f"passive drop from foot height {q0[1]} m, theta = ({q0[2]:.2f}, {q0[3]:.2f}) rad")
    traj = simulate(robot, _Passive(), q0, v0, 3.0, phase="flight", mu=1.0, progress=print)
    figure = Figure(figsize=(10.0, 4.0), layout="constrained")
    ax_frames, ax_com = figure.subplots(1, 2)
    plot_frames(robot, traj.q, t=traj.t, count=8, com=True, ax=ax_frames)
    plot_com_path(robot, traj.q, phase=traj.phase, ax=ax_com)
    path = save_figure(figure, out / "demo_com.png")
    print(f"wrote {path}")
    html = write_trajectory_html(robot, traj, out / "demo.html", title="pinhop demo: passive drop")
    print(f"wrote {html} (open it in a browser: a self-contained meshcat animation)")
    return path


def _angles(text: str) -> tuple[float, float]:
    try:
        first, second = (float(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}, expected two angles in degrees separated by a comma, e.g. 120,30"
        ) from None
    return math.radians(first), math.radians(second)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}, expected an integer >= 1")
    return value


def _command(args: argparse.Namespace) -> GaitCommand:
    from pinhop.plan import GaitCommand

    speed = None if args.speed is None or args.speed == 0 else args.speed
    if args.step == 0:
        speed = None
    return GaitCommand(
        step=args.step,
        speed=speed,
        mu=args.mu if args.planner_mu is None else args.planner_mu,
        phi_d=None if args.phi_d is None else math.radians(args.phi_d),
        theta_td=args.theta_td,
    )


def run_hop(args: argparse.Namespace) -> dict:
    """Plan (or load from the cache) and simulate the gait, write its outputs; returns the
    summary."""
    from pinhop.gait import run_gait
    from pinhop.model import load_acrobot
    from pinhop.plan import plan_gait
    from pinhop.report import write_gait_outputs
    from pinhop.viz import play_live
    from pinhop.world import World

    robot = load_acrobot()
    command = _command(args)
    cache = None if args.no_cache else args.cache
    start = time.perf_counter()
    plan = plan_gait(robot, command, cache_dir=cache, progress=print)
    report = plan.report(robot)
    print(
        f"plan: {time.perf_counter() - start:.2f} s; step {report['advance']:.3f} m in "
        f"{report['cycle_time']:.3f} s ({report['speed']:.3f} m/s), flight "
        f"{report['flight_time']:.3f} s, lift-off {report['liftoff_direction_deg']:.2f} deg "
        f"with L = {report['liftoff_momentum']:.3f} kg m^2/s, touchdown in "
        f"({report['touchdown_posture_deg'][0]:.2f}, {report['touchdown_posture_deg'][1]:.2f})"
        f" deg, peak torque {report['peak_torque']:.1f} N m"
    )
    result = run_gait(robot, plan, args.cycles, world=World(mu=args.mu), progress=print)
    for path in write_gait_outputs(robot, result, args.out):
        print(f"wrote {path}")
    if args.viewer:
        play_live(robot, result.trajectory, repeat=None)
    return result.summary()


def run_plan(args: argparse.Namespace) -> dict:
    """Plan a cycle (or load a saved one), print what it reports, optionally save it."""
    from pinhop.model import load_acrobot
    from pinhop.plan import GaitPlan, plan_gait

    robot = load_acrobot()
    if args.load is not None:
        plan = GaitPlan.load(args.load)
    else:
        cache = None if args.no_cache else args.cache
        plan = plan_gait(robot, _command(args), cache_dir=cache, progress=print)
    report = plan.report(robot)
    print(json.dumps({"command": plan.command.key(), "report": report}, indent=2, default=float))
    if args.save is not None:
        print(f"wrote {plan.save(args.save)}")
    return report


def _gait_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--step", type=float, default=1.0, help="step per cycle [m] (default 1)")
    parser.add_argument(
        "--speed",
        type=float,
        default=0.3,
        help="average speed [m/s] (default 0.3; 0: the planner chooses the cycle time)",
    )
    parser.add_argument(
        "--mu", type=float, default=1.0, help="the ground's friction coefficient (default 1)"
    )
    parser.add_argument(
        "--planner-mu", type=float, default=None, help="the mu the planner assumes (default --mu)"
    )
    parser.add_argument(
        "--phi-d", type=float, default=None, help="impose a lift-off direction [deg]"
    )
    parser.add_argument(
        "--theta-td",
        type=_angles,
        default=None,
        help="impose a touchdown posture theta1,theta2 [deg]",
    )
    parser.add_argument("--cache", type=Path, default=default_cache_dir(), help="plan cache")
    parser.add_argument("--no-cache", action="store_true", help="plan afresh, store nothing")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pinhop", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    hop = sub.add_parser("hop", help="continuous hopping gait (the default)")
    plan = sub.add_parser("plan", help="plan one gait cycle, print it, save it")
    demo = sub.add_parser("demo", help="passive drop-and-fall simulation")
    _gait_arguments(hop)
    _gait_arguments(plan)
    hop.add_argument("--cycles", type=_positive_int, default=3, help="gait cycles (default 3)")
    hop.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    plan.add_argument("--save", type=Path, default=None, help="write the plan to this JSON file")
    plan.add_argument("--load", type=Path, default=None, help="inspect a saved plan instead")
    for p in (parser, hop, demo):
        p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinhop`` console script; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["robustness"]:  # the campaign has its own options (pinhop.campaign)
        from pinhop.campaign import campaign_main

        try:
            return campaign_main(argv[1:])
        except PinhopError as exc:
            print(f"pinhop: error: {exc}", file=sys.stderr)
            return 2
    args = _parser().parse_args(argv)
    try:
        if args.command == "demo":
            run_demo(args.out)
        elif args.command == "plan":
            run_plan(args)
        else:  # plain ``pinhop``: the nominal gait
            if args.command is None:
                args = _parser().parse_args(["hop", "--out", str(args.out)])
            run_hop(args)
    except PinhopError as exc:
        print(f"pinhop: error: {exc}", file=sys.stderr)
        return 2
    return 0
