"""The ``pinhop`` command.

- ``pinhop hop [--step M] [--speed V] [--mu MU] [--planner-mu MU] [--phi-d DEG]
  [--theta-td DEG,DEG] [--plant SPEC] [--simulator pinhop|mujoco] [--cycles N] [--out DIR]
  [--viewer]`` (also plain ``pinhop [--out DIR]`` and ``python -m pinhop``): plans the cycle
  for the command (or loads it from the plan cache; the nominal command is a 1.0 m step at
  0.3 m/s on mu = 1) on the model (the shipped URDF's robot) and simulates that many cycles of
  the plant (the model's robot changed by ``--plant``, :func:`plant_params`) on a flat ground
  with the one friction coefficient ``--mu`` (the planner assumes ``--planner-mu``, default the
  same) in pinhop's simulator or MuJoCo's, printing a line per phase and cycle, and writes
  ``gait.html`` (meshcat animation), the figures (PNG), ``trajectory.npz`` and ``summary.json``
  (with the plant's and the model's parameters) to DIR (default ``out/``).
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
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import fields, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pinhop import default_cache_dir
from pinhop.errors import ModelError, PinhopError
from pinhop.gait.jobs import add_latency_arguments, latency_of
from pinhop.robot.model import AcrobotParams

if TYPE_CHECKING:
    from pinhop.plan import GaitCommand
    from pinhop.sim.trajectory import Trajectory

__all__ = [
    "PLANT_KEYS",
    "main",
    "plant_params",
    "run_demo",
    "run_hop",
    "run_plan",
]

PLANT_KEYS = tuple(f.name for f in fields(AcrobotParams))
"""The parameters ``--plant`` may change (:class:`pinhop.robot.model.AcrobotParams`)."""
_PLANT_ITEM = re.compile(r"^\s*(\w+)\s*([=*])\s*(.*?)\s*$")


class _Passive:
    """Zero elbow torque in every phase."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


def run_demo(out: Path) -> Path:
    """Passive drop-and-fall: simulate, print the events, plot the CoM. Returns the PNG path."""
    from matplotlib.figure import Figure

    from pinhop.robot.model import load_acrobot
    from pinhop.sim.simulate import simulate
    from pinhop.viz import write_trajectory_html
    from pinhop.viz.figures import plot_com_path, plot_frames, save_figure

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


def plant_params(spec: str, nominal: AcrobotParams) -> AcrobotParams:
    """The plant's parameters: ``nominal`` changed by a ``--plant`` spec.

    Args:
        spec: comma-separated items, each ``NAME=VALUE`` (the value itself, SI units: kg, m,
            kg m^2 about the link's CoM, N m, rad/s) or ``NAME*FACTOR`` (the nominal value
            times FACTOR), NAME one of :data:`PLANT_KEYS`; e.g. ``m2*1.1,I1=0.1``. An empty
            spec is the nominal robot.
        nominal: the model's parameters.

    Raises:
        ModelError: an item that is not NAME=VALUE or NAME*FACTOR, an unknown or repeated
            NAME, a VALUE or FACTOR that is not a finite number, or a resulting parameter
            that is not > 0 (each message names the item and what is accepted).
    """
    changes: dict[str, float] = {}
    accepted = f"NAME=VALUE or NAME*FACTOR with NAME one of {', '.join(PLANT_KEYS)}"
    for item in filter(None, (part.strip() for part in spec.split(","))):
        match = _PLANT_ITEM.match(item)
        if match is None:
            raise ModelError(f"--plant item {item!r}, expected {accepted}")
        name, op, text = match.groups()
        if name not in PLANT_KEYS:
            raise ModelError(
                f"--plant item {item!r}: unknown parameter {name!r}, expected {accepted}"
            )
        if name in changes:
            raise ModelError(f"--plant item {item!r}: {name} given twice, expected it once")
        try:
            number = float(text)
        except ValueError:
            number = math.nan
        if not math.isfinite(number):
            raise ModelError(f"--plant item {item!r}: {text!r} is not a finite number")
        changes[name] = number if op == "=" else getattr(nominal, name) * number
    try:
        return replace(nominal, **changes)
    except ModelError as exc:
        raise ModelError(f"--plant {spec!r}: {exc}") from None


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
    from pinhop.gait.report import write_gait_outputs
    from pinhop.plan import plan_gait
    from pinhop.robot.model import load_acrobot
    from pinhop.sim.simulate import simulate
    from pinhop.viz import play_live
    from pinhop.world import World

    robot = load_acrobot()  # the model: what the planner and the controllers know
    plant = robot
    if args.plant:
        plant = load_acrobot(params=plant_params(args.plant, robot.params))
        print(f"plant: {args.plant} (the model is the nominal robot)")
    simulator: Callable[..., Trajectory]
    if args.simulator == "mujoco":
        from pinhop.sim.mujoco.plant import simulate_mujoco as simulator
    else:
        simulator = simulate
    command = _command(args)
    cache = None if args.no_cache else args.cache
    start = time.perf_counter()
    plan = plan_gait(robot, command, cache_dir=cache, progress=print)
    report = plan.report()
    print(
        f"plan: {time.perf_counter() - start:.2f} s; step {report['advance']:.3f} m in "
        f"{report['cycle_time']:.3f} s ({report['speed']:.3f} m/s), flight "
        f"{report['flight_time']:.3f} s, lift-off {report['liftoff_direction_deg']:.2f} deg "
        f"with L = {report['liftoff_momentum']:.3f} kg m^2/s, touchdown in "
        f"({report['touchdown_posture_deg'][0]:.2f}, {report['touchdown_posture_deg'][1]:.2f})"
        f" deg, peak torque {report['peak_torque']:.1f} N m"
    )
    world = World(mu=args.mu)
    result = run_gait(
        plant,
        plan,
        args.cycles,
        world=world,
        model=robot,
        progress=print,
        simulator=simulator,
        identify=not args.no_identify,
        latency=latency_of(args),
    )
    for path in write_gait_outputs(plant, result, args.out):
        print(f"wrote {path}")
    if args.viewer:
        play_live(plant, result.trajectory, repeat=None)
    return result.summary()


def run_plan(args: argparse.Namespace) -> dict:
    """Plan a cycle (or load a saved one), print what it reports, optionally save it."""
    from pinhop.plan import GaitPlan, check_plan, plan_gait
    from pinhop.robot.model import load_acrobot

    robot = load_acrobot()
    if args.load is not None:
        plan = GaitPlan.load(args.load, robot)
    else:
        cache = None if args.no_cache else args.cache
        plan = plan_gait(robot, _command(args), cache_dir=cache, progress=print)
    report = plan.report()
    # the dense margins the planner recorded; a plan saved before they were (format 2) is
    # checked here
    margins = plan.margins or check_plan(plan)
    report["dense_margins"] = margins.to_json()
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
    hop.add_argument(
        "--plant",
        default="",
        metavar="SPEC",
        help="the simulated robot, changed from the model (the shipped URDF's robot, which the "
        "planner and the controllers keep): comma-separated NAME=VALUE (SI units) or "
        "NAME*FACTOR (relative), NAME one of " + ", ".join(PLANT_KEYS) + "; e.g. "
        "m2*1.1,I1=0.1 (default: the plant is the model)",
    )
    hop.add_argument(
        "--no-identify",
        action="store_true",
        help="the controllers keep the model (by default they identify the plant from its "
        "first phase B and flight and re-plan the gait on it, pinhop.robot.identify)",
    )
    add_latency_arguments(hop)
    hop.add_argument(
        "--simulator",
        choices=("pinhop", "mujoco"),
        default="pinhop",
        help="the plant's simulator: pinhop's rigid contact (default) or MuJoCo's soft one "
        "(pinhop.sim.mujoco)",
    )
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
