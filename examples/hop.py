"""One controlled hop of the acrobot: lift-off stance (section 3), flight (section 4), touchdown.

Starts at the earliest point of the planned arc U_dC (phi_d = 60 deg, theta_td = the paper's
(120, -30) deg, ours (120, +30) deg), runs the lift-off controller until lam_z = 0, the flight
controller until the foot touches the ground, applies the inelastic no-slip impact and stops.
It runs on the paper's ideal contact (``mu=math.inf``): the lift-off by lam_z -> 0 needs
unbounded friction (DESIGN.md, Findings).
Writes ``hop.png`` (stroboscopic frames and the CoM path), ``hop.html`` (meshcat animation)
and prints the lift-off and touchdown numbers. With ``--viewer`` it also plays the hop in
meshcat's web viewer.

Usage: python examples/hop.py --out out/ [--viewer]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pinhop import load_acrobot
from pinhop.paper.flight.controller import FlightController
from pinhop.paper.hop import HopController
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import plan_liftoff
from pinhop.paper.liftoff.zero_dynamics import default_flight_planner
from pinhop.sim.simulate import simulate
from pinhop.viz import play_live, write_trajectory_html
from pinhop.viz.figures import plot_com_path, plot_frames, save_figure


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    args = parser.parse_args(argv)
    robot = load_acrobot()
    phi_d, theta_td = math.radians(60.0), (math.radians(120.0), math.radians(30.0))
    print("planning the lift-off (d_C, x_lo, t_f, L_d, U_dC) ...")
    plan = plan_liftoff(robot, phi_d, theta_td)
    print(f"d_C = {plan.d:.4f} m, t_f = {plan.t_f:.4f} s, L_d = {plan.desired_momentum:.4f}")
    controller = HopController(
        LiftoffController(robot, plan),
        FlightController(robot, theta_td, default_flight_planner(robot, theta_td)),
    )
    q0, v0 = plan.arc.start
    traj = simulate(
        robot, controller, q0, v0, 2.0, mu=math.inf, stop_after=("touchdown",), progress=print
    )
    liftoff, touchdown = traj.events_of("liftoff")[0], traj.events_of("touchdown")[0]
    vcom = robot.com_velocity(liftoff.q, liftoff.v)
    summary = {
        "liftoff_direction_deg": math.degrees(math.atan2(vcom[1], vcom[0])),
        "liftoff_momentum": robot.angular_momentum(liftoff.q, liftoff.v),
        "flight_time": touchdown.t - liftoff.t,
        "touchdown_posture_deg": np.degrees(touchdown.q[2:]).tolist(),
        "impulse": touchdown.info["impulse"].tolist(),
        "momentum_about_foot_after_impact": robot.angular_momentum_about_foot(
            touchdown.q, touchdown.info["v_plus"]
        ),
    }
    for key, value in summary.items():
        print(f"{key:<34s} {np.round(value, 4)}")
    figure = Figure(figsize=(10.0, 4.0), layout="constrained")
    frames, com = figure.subplots(1, 2)
    plot_frames(robot, traj.q, t=traj.t, count=12, com=True, ax=frames)
    plot_com_path(robot, traj.q, phase=traj.phase, ax=com)
    frames.set_title("one hop: lift-off stance, flight, touchdown")
    print(f"wrote {save_figure(figure, args.out / 'hop.png')}")
    print(f"wrote {write_trajectory_html(robot, traj, args.out / 'hop.html', title='pinhop hop')}")
    if args.viewer:
        play_live(robot, traj, repeat=None)
    return summary


if __name__ == "__main__":
    main()
