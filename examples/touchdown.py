"""After touchdown (paper section 5): the impact, then phase A to rest at x_eq (Fig. 9).

The robot lands in the paper's posture theta_td = (120, -30) deg, which is (120, +30) deg in
pinhop's convention, with its CoM moving forward and down (``--speed`` at ``--descent`` deg
below the horizontal) and angular momentum ``--momentum`` about the CoM. The inelastic impact
maps the velocity; phase A (:class:`pinhop.paper.phase_a.PhaseAController`) vaults the CoM
over the foot, letting gravity remove the momentum about the foot, into the equilibrium with
theta2 = ``--theta2-eq`` (default 112 deg, the paper's theta_eq = (70.2, 248) deg in its
convention; ``--free`` lets the touchdown's energy choose), and the balance controller holds it.
Everything runs in the real Pinocchio simulation with friction ``--mu``.

Writes to ``--out`` (default ``out/``):
    fig9_phase_a_frames.png     stroboscopic frames of phase A with the CoM path (Fig. 9)
    touchdown_contact.png       lam_z and lam_x over time with lam_min and the friction cone
    touchdown_angles.png        theta1, theta2, the theta2 curve, theta_eq and the handover
    touchdown_summary.json      impulse, theta_eq, settling, margins, active QP bounds

Usage: python examples/touchdown.py --out out/ [--viewer]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pinhop.contact.laws import stance_dynamics, touchdown_impact
from pinhop.paper.phase_a.controller import PhaseAController, pre_impact_state
from pinhop.robot.model import load_acrobot
from pinhop.sim.simulate import simulate
from pinhop.viz import play_live
from pinhop.viz.figures import plot_frames, save_figure

THETA_TD_DEG = (120.0, 30.0)  # ours; the paper's (120, -30) deg
SAMPLE = 1e-3  # [s]


def _parse(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--speed", type=float, default=2.5, help="CoM speed at touchdown [m/s]")
    parser.add_argument("--descent", type=float, default=40.0, help="CoM descent angle [deg]")
    parser.add_argument("--momentum", type=float, default=-3.0, help="L at touchdown [kg m^2/s]")
    parser.add_argument("--mu", type=float, default=1.0, help="friction coefficient")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated time [s]")
    parser.add_argument("--theta2-eq", type=float, default=112.0, help="target theta2 [deg]")
    parser.add_argument("--free", action="store_true", help="theta_eq chosen by the energy")
    parser.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    return parser.parse_args(argv)


def _contact_figure(times, lam, controller, mu, path: Path) -> None:
    figure = Figure(figsize=(7, 4.5), layout="constrained")
    ax = figure.subplots()
    ax.plot(times, lam[:, 1], label="λz [N]")
    ax.plot(times, lam[:, 0], label="λx [N]")
    ax.plot(times, mu * lam[:, 1], "k:", lw=1, label="±μ λz (cone)")
    ax.plot(times, -mu * lam[:, 1], "k:", lw=1)
    qp_mu = controller.friction_margin * mu
    ax.plot(times, qp_mu * lam[:, 1], "r:", lw=1, label=f"±{qp_mu:.2f} λz (QP cone)")
    ax.plot(times, -qp_mu * lam[:, 1], "r:", lw=1)
    ax.axhline(controller.lambda_min, color="r", ls="--", lw=1, label="λ_min")
    if controller.t_handover is not None:
        ax.axvline(controller.t_handover, color="gray", lw=1, label="handover to balance")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("contact force [N]")
    ax.legend(loc="best", fontsize="small")
    save_figure(figure, path)


def _angles_figure(times, qs, controller, path: Path) -> None:
    figure = Figure(figsize=(7, 4.5), layout="constrained")
    ax = figure.subplots()
    plan = controller.plan
    ax.plot(times, np.degrees(qs[:, 2]), label="θ1")
    ax.plot(times, np.degrees(qs[:, 3]), label="θ2 (relative)")
    window = times[times <= plan.transition_time]
    curve = np.array([plan.curve(t)[0] for t in window])
    ax.plot(window, np.degrees(curve), "--", label="θ2 curve (quadratic, rate match, bump)")
    for k, name in enumerate(("θ1_eq", "θ2_eq")):
        ax.axhline(math.degrees(plan.theta_eq[k]), color=f"C{k}", ls=":", lw=1, label=name)
    if controller.t_handover is not None:
        ax.axvline(controller.t_handover, color="gray", lw=1, label="handover to balance")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("angle [deg] (pinhop's convention)")
    ax.legend(loc="best", fontsize="small")
    save_figure(figure, path)


def main(argv: list[str] | None = None) -> dict:
    """Run the example; returns the summary written to touchdown_summary.json."""
    args = _parse(argv)
    robot = load_acrobot()
    descent = math.radians(-args.descent)
    velocity = (args.speed * math.cos(descent), args.speed * math.sin(descent))
    q, v_minus = pre_impact_state(robot, np.radians(THETA_TD_DEG), velocity, args.momentum)
    impact = touchdown_impact(robot, q, v_minus, args.mu)
    print(
        f"touchdown: impulse {impact.impulse.round(4)} N s (|Λx|/Λz = "
        f"{impact.check.friction_ratio:.3f}), momentum about the foot "
        f"{robot.angular_momentum_about_foot(q, v_minus):.3f} kg m^2/s"
    )
    target = None if args.free else math.radians(args.theta2_eq)
    controller = PhaseAController(robot, mu=args.mu, theta2_target=target)
    plan = controller.start(0.0, q, impact.v_plus)
    print(
        f"phase A plan: theta_eq = {np.degrees(plan.theta_eq).round(3)} deg, "
        f"T_s = {plan.transition_time} s, bump {plan.curve.bump:.4f} rad"
    )
    traj = simulate(robot, controller, q, impact.v_plus, args.duration, phase="stance", mu=args.mu)
    times = np.arange(0.0, traj.t_end, SAMPLE)
    qs, vs = traj.sample(times)
    lam = np.array(
        [
            stance_dynamics(robot, q_k, v_k, controller.solve(t, q_k, v_k).tau).lam
            for t, q_k, v_k in zip(times, qs, vs, strict=True)
        ]
    )
    offsets = np.array([robot.com(q_k)[0] - q_k[0] for q_k in qs])
    print(
        f"phase A: events {[e.kind for e in traj.events]}, handover at {controller.t_handover} s, "
        f"final |x_G - x_O| = {abs(offsets[-1]):.2e} m"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    figure = Figure(figsize=(8, 4), layout="constrained")
    plot_frames(robot, qs, t=times, count=14, com=True, ax=figure.subplots())
    save_figure(figure, args.out / "fig9_phase_a_frames.png")
    _contact_figure(times, lam, controller, args.mu, args.out / "touchdown_contact.png")
    _angles_figure(times, qs, controller, args.out / "touchdown_angles.png")
    counts: dict[str, int] = {}
    for _, names in controller.active_log:
        for name in names:
            counts[name] = counts.get(name, 0) + 1
    summary = {
        "impulse": impact.impulse.tolist(),
        "impulse_friction_ratio": impact.check.friction_ratio,
        "theta_eq_deg": np.degrees(plan.theta_eq).tolist(),
        "transition_time": plan.transition_time,
        "bump": plan.curve.bump,
        "handover_time": controller.t_handover,
        "events": [e.kind for e in traj.events],
        "final_com_offset": float(offsets[-1]),
        "final_rate": float(np.abs(vs[-1, 2:]).max()),
        "normal_margin": float(lam[:, 1].min() - controller.lambda_min),
        "max_friction_ratio": float(np.max(np.abs(lam[:, 0]) / lam[:, 1])),
        "active_bounds": counts,
    }
    (args.out / "touchdown_summary.json").write_text(json.dumps(summary, indent=2))
    print(f"figures and summary in {args.out}/")
    if args.viewer:
        play_live(robot, traj, repeat=None)
    return summary


if __name__ == "__main__":
    main()
