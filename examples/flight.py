"""Flight phase of the hopping acrobot (paper section 4): Figs. 7 and 8.

From a lift-off state (CoM at ``--speed`` along phi_d = 60 deg, angular momentum the exact L_d
of the planned flight), the flight controller swings theta2 so that the robot lands in the
paper's posture theta_td = (120, -30) deg, which is (120, +30) deg in pinhop's convention, at
the ballistic landing time t_f. The PD hold of theta2_td is run beside as the baseline. Both
land on the paper's ideal contact (``mu=math.inf``).

Writes to ``--out`` (default ``out/``):
    fig7_flight_angles.png  theta1, theta2 and their references over time (Fig. 7)
    fig8_flight_frames.png  stroboscopic frames with the CoM parabola (Fig. 8)
    flight_summary.json     L, t_f, reachable interval, touchdown errors, peak torque

Usage: python examples/flight.py --out out/ [--viewer]  (--viewer: play it in meshcat's web
viewer; the URL is printed)
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pinhop.paper.flight.controller import FlightController, PDHoldController, flight_reference
from pinhop.paper.flight.planner import FlightPlanner, ballistic_liftoff_state
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate
from pinhop.viz import play_live
from pinhop.viz.figures import plot_frames, save_figure

THETA_TD_DEG = (120.0, 30.0)  # ours; the paper's (120, -30) deg
PHI_D_DEG = 60.0


def _touchdown(traj):
    events = traj.events_of("touchdown")
    return events[0] if events else None


def _figure_angles(traj, baseline, plan, reference, theta_td, path: Path) -> None:
    flight = traj.phase == "flight"
    base = baseline.phase == "flight"
    figure = Figure(figsize=(7, 6), layout="constrained")
    axes = figure.subplots(2, 1, sharex=True)
    t17 = np.linspace(plan.path.t_s, plan.t_f, 20)
    theta17, _ = reference(t17)
    for k, ax in enumerate(axes):
        name = f"theta{k + 1}"
        ax.plot(traj.t[flight], np.degrees(traj.q[flight, 2 + k]), label=f"{name} (controller)")
        planned = plan.theta1 if k == 0 else plan.theta2
        ax.plot(plan.grid, np.degrees(planned), "--", label=f"{name} planned path")
        ax.plot(t17, np.degrees(theta17[:, k]), ":", lw=3, label="reference (17)")
        ax.plot(
            baseline.t[base],
            np.degrees(baseline.q[base, 2 + k]),
            alpha=0.6,
            label=f"{name} (PD hold baseline)",
        )
        ax.plot([plan.t_f], [math.degrees(theta_td[k])], "k*", ms=12, label="theta_td at t_f")
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[1].set_xlabel("time since lift-off [s]")
    axes[0].set_title("Fig. 7: configuration variables in flight (theta2 in pinhop's sign)")
    save_figure(figure, path)


def _figure_frames(robot, traj, path: Path, frames: int = 9) -> None:
    flight = traj.phase == "flight"
    figure = Figure(figsize=(8, 4.5), layout="constrained")
    ax = figure.subplots()
    plot_frames(robot, traj.q[flight], t=traj.t[flight], count=frames, com=True, ax=ax)
    ax.set_title("Fig. 8: frames in flight with the CoM parabola (later frames darker)")
    save_figure(figure, path)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--speed", type=float, default=2.5, help="CoM speed at lift-off [m/s]")
    parser.add_argument("--theta1-lo", type=float, default=90.0, help="theta1 at lift-off [deg]")
    parser.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    robot = load_acrobot()
    theta_td = tuple(math.radians(a) for a in THETA_TD_DEG)
    planner = FlightPlanner(robot, theta_td)
    bracket = (math.radians(-170.0), math.radians(-5.0))
    q0, v0 = ballistic_liftoff_state(
        robot,
        math.radians(args.theta1_lo),
        args.speed,
        math.radians(PHI_D_DEG),
        bracket,
        planner,
    )
    plan = planner.plan(0.0, q0, v0)
    print(
        f"plan: L = {plan.momentum:.4f} kg m^2/s, t_f = {plan.t_f:.4f} s, reachable theta1(t_f)"
        f" in [{math.degrees(plan.interval[0]):.2f}, {math.degrees(plan.interval[1]):.2f}] deg"
    )
    controller = FlightController(robot, theta_td, planner)
    traj = simulate(
        robot, controller, q0, v0, plan.t_f + 0.01, "flight", mu=math.inf, max_step=0.005
    )
    touchdown = _touchdown(traj)
    error = np.degrees(touchdown.q[2:] - np.array(theta_td))
    print(f"flight: touchdown at {touchdown.t:.4f} s, posture error {error.round(6)} deg")
    baseline = simulate(
        robot,
        PDHoldController(theta_td[1]),
        q0,
        v0,
        plan.t_f + 0.05,
        phase="flight",
        mu=math.inf,
        max_step=0.005,
    )
    base_td = _touchdown(baseline)
    base_error = np.degrees(base_td.q[2:] - np.array(theta_td))
    print(f"baseline: PD hold touchdown at {base_td.t:.4f} s, error {base_error.round(3)} deg")
    reference = flight_reference(robot, theta_td, plan.momentum, plan.t_f)
    _figure_angles(traj, baseline, plan, reference, theta_td, args.out / "fig7_flight_angles.png")
    _figure_frames(robot, traj, args.out / "fig8_flight_frames.png")
    flight = traj.phase == "flight"
    summary = {
        "theta_td_deg_ours": THETA_TD_DEG,
        "theta_td_deg_paper": (THETA_TD_DEG[0], -THETA_TD_DEG[1]),
        "L": plan.momentum,
        "t_f": plan.t_f,
        "paper": {"L": 2.41, "t_f": 0.71},
        "reachable_theta1_deg": [math.degrees(a) for a in plan.interval],
        "touchdown_t": touchdown.t,
        "touchdown_error_deg": error.tolist(),
        "touchdown_theta2dot": float(touchdown.v[3]),
        "peak_torque": float(np.abs(traj.tau[flight]).max()),
        "baseline_touchdown_t": base_td.t,
        "baseline_error_deg": base_error.tolist(),
    }
    (args.out / "flight_summary.json").write_text(json.dumps(summary, indent=2))
    print(f"figures: {args.out}/fig7_flight_angles.png, {args.out}/fig8_flight_frames.png")
    if args.viewer:
        play_live(robot, traj, repeat=None)
    return summary


if __name__ == "__main__":
    main()
