"""The gait family (issue 10, item 6): plan a range of step and speed commands and draw what
each cycle costs (cycle time, flight time, peak torque, peak elbow power, energy per metre)
and its smallest margins between the knots (friction, normal force, clearance: the plan's
dense check, not the knots').

Plans each command of the sweep ``--steps`` x ``--speeds`` (plus hopping in place with
``--in-place``) at the planner's ``--mu``, from the plan cache where it has them; a command
without a cycle is recorded as such (no diagnosis, which costs a continuation search per
command). Writes ``gait_family.png`` and ``gait_family.json`` to ``--out``. The full default
sweep takes minutes on one core (the shipped seeds make its neighbours fast).

Usage: python examples/gait_family.py --out out/ [--steps 0.5,1,2] [--speeds 0.2,0.3,0.5]
    [--in-place] [--mu 1.0]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pinhop import default_cache_dir, load_acrobot
from pinhop.plan import GaitCommand, InfeasibleCommandError, plan_gait
from pinhop.plan.family import family_figure, family_point
from pinhop.viz.figures import save_figure


def _floats(text: str) -> list[float]:
    return [float(part) for part in text.split(",") if part]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--steps", type=_floats, default=_floats("0.25,0.5,1,1.5,2,2.5,3"))
    parser.add_argument("--speeds", type=_floats, default=_floats("0.2,0.3,0.5"))
    parser.add_argument("--in-place", action="store_true", help="add hopping in place")
    parser.add_argument("--mu", type=float, default=1.0, help="the planner's friction")
    parser.add_argument("--cache", type=Path, default=default_cache_dir(), help="plan cache")
    args = parser.parse_args(argv)

    robot = load_acrobot()
    commands = [
        GaitCommand(step=step, speed=speed, mu=args.mu)
        for speed in args.speeds
        for step in args.steps
    ]
    if args.in_place:
        commands.append(GaitCommand(step=0.0, speed=None, mu=args.mu))
    points, infeasible = [], []
    for command in commands:
        try:
            plan = plan_gait(robot, command, cache_dir=args.cache, diagnose=False)
        except InfeasibleCommandError as error:
            print(f"step {command.step} m at {command.speed} m/s: {error}")
            infeasible.append((command.step, command.speed))
            continue
        point = family_point(plan)
        print(
            f"step {command.step} m at {command.speed} m/s: cycle {point.cycle_time:.2f} s, "
            f"flight {point.flight_time:.3f} s, peak {point.peak_torque:.1f} N m, "
            f"{point.energy_per_metre:.1f} J/m, friction margin {point.friction_margin:.3f}"
        )
        points.append(point)
    args.out.mkdir(parents=True, exist_ok=True)
    figure = save_figure(family_figure(points, infeasible), args.out / "gait_family.png")
    summary = {
        "mu": args.mu,
        "planned": [p.to_json() for p in points],
        "infeasible": [{"step": step, "speed": speed} for step, speed in infeasible],
    }
    (args.out / "gait_family.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {figure} and {args.out / 'gait_family.json'}")
    return summary


if __name__ == "__main__":
    main()
