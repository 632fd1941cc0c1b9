"""The ``pinhop`` command.

- ``pinhop hop [--cycles N] [--phi-d DEG] [--theta-td DEG,DEG] [--out DIR] [--viewer]``
  (also plain ``pinhop [--out DIR]`` and ``python -m pinhop``): plans (or loads from the plan
  cache) and simulates the nominal continuous hopping gait, printing a line per phase and
  cycle, and writes ``gait.html`` (meshcat animation), Figs. 3-10 (PNG), ``trajectory.npz``
  and ``summary.json`` to DIR (default ``out/``).
- ``pinhop demo [--out DIR]``: a passive drop that touches down, rocks on its foot and falls
  over; prints the hybrid events and writes ``demo_com.png`` and ``demo.html``.

Angles on the command line are in degrees, in pinhop's convention (theta2 counter-clockwise;
the paper's theta_td = (120, -30) deg is ours (120, 30)).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinhop.errors import PinhopError

__all__ = ["default_cache_dir", "main", "run_demo", "run_hop"]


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


def run_hop(args: argparse.Namespace) -> dict:
    """Plan and simulate the gait, write its outputs; returns the summary."""
    from pinhop.gait import GaitTargets, plan_cycle, run_gait
    from pinhop.model import load_acrobot
    from pinhop.report import write_gait_outputs
    from pinhop.viz import play_live

    robot = load_acrobot()
    theta_td = GaitTargets().theta_td if args.theta_td is None else args.theta_td
    targets = GaitTargets(phi_d=math.radians(args.phi_d), theta_td=theta_td)
    cache = None if args.no_cache else args.cache
    plan = plan_cycle(robot, targets, cache_dir=cache, progress=print)
    result = run_gait(robot, plan, args.cycles, progress=print)
    for path in write_gait_outputs(robot, result, args.out):
        print(f"wrote {path}")
    if args.viewer:
        play_live(robot, result.trajectory, repeat=None)
    return result.summary()


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pinhop", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    hop = sub.add_parser("hop", help="continuous hopping gait (the default)")
    demo = sub.add_parser("demo", help="passive drop-and-fall simulation")
    hop.add_argument("--cycles", type=_positive_int, default=3, help="gait cycles (default 3)")
    hop.add_argument(
        "--phi-d", type=float, default=55.0, help="lift-off direction [deg] (default 55)"
    )
    hop.add_argument(
        "--theta-td",
        type=_angles,
        default=None,
        help="touchdown posture theta1,theta2 [deg] (default 93,-10)",
    )
    hop.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    hop.add_argument("--cache", type=Path, default=default_cache_dir(), help="plan cache")
    hop.add_argument("--no-cache", action="store_true", help="plan afresh, store nothing")
    for p in (parser, hop, demo):
        p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinhop`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "demo":
            run_demo(args.out)
        else:  # plain ``pinhop``: the nominal gait
            if args.command is None:
                args = _parser().parse_args(["hop", "--out", str(args.out)])
            run_hop(args)
    except PinhopError as exc:
        print(f"pinhop: error: {exc}", file=sys.stderr)
        return 2
    return 0
