"""Stance phase of the hopping acrobot (paper section 3): lift-off control, Figs. 3-6.

Plans the lift-off for the paper's target, phi_d = 60 deg and theta_td = (120, -30) deg, which
is (120, +30) deg in pinhop's convention: t_f(d) over d, d_C, the lift-off state x_lo with the
exact L_d of the planned flight, and the arc U_dC of the zero dynamics. It then simulates the
closed loop from the earliest point of U_dC in the Pinocchio hybrid simulation, through the
lift-off (lam_z = 0) and the hand-over flight to the touchdown, on the paper's ideal contact
(``mu=math.inf``: this lift-off needs unbounded friction, DESIGN.md Findings). With
``--perturbed N`` it also runs N seeded perturbed starts (angles +-2 deg, rates +-0.1 rad/s)
with the re-planning controller (d and a torque shaping re-planned from the actual start by
shooting) and the fixed-d baseline.

U_d needs 30-70 N m of elbow torque: a 20 N m elbow cannot realise this lift-off (the default
robot has 80 N m; ``--torque-limit`` overrides it).

Fig. 3 is t_f(d) over the whole range of d where (13) has a physical solution (ideal contact, as
in the paper), found by a d-scan of [-0.6, 0.6] m at ``--step`` (default 1 cm) with both momentum
rules (the exact L_d of the planned flight, and the paper's (16)); each end of the range is
marked with what stops it, and d_C is re-checked on that scan.

Writes to ``--out`` (default ``out/``):
    fig3_flight_time.png   t_f against d for both rules, feasible d, d_C, the range's stops
    fig4_com_path.png      the CoM on the line l during the stance (Fig. 4)
    fig5_momentum.png      L and L_d (if lift-off happened now) over the stance (Fig. 5)
    fig6_frames.png        stroboscopic frames of the stance and lift-off (Fig. 6)
    liftoff_summary.json   d_C, x_lo, t_f, L_d, errors, friction, peak torque, perturbed runs

Usage: python examples/liftoff.py --out out/ [--step 0.01] [--perturbed 20] [--viewer]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib.figure import Figure

from pinhop.errors import PinhopError
from pinhop.paper.analysis import perturbed_starts, stance_friction
from pinhop.paper.flight.planner import exact_momentum
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import (
    LiftoffSettings,
    SweepPoint,
    evaluate_offset,
    physical_ranges,
    plan_liftoff,
)
from pinhop.robot.model import AcrobotParams, load_acrobot
from pinhop.sim.simulate import simulate
from pinhop.viz import play_live
from pinhop.viz.figures import plot_com_path, plot_frames, save_figure

PHI_D_DEG = 60.0
THETA_TD_DEG = (120.0, 30.0)  # ours; the paper's (120, -30) deg


def _liftoff_metrics(robot, controller, trajectory) -> dict:
    """Direction, L and L_d at the first lift-off, or the events if there is none."""
    events = trajectory.events_of("liftoff")
    if not events:
        return {"liftoff": False, "events": [e.kind for e in trajectory.events]}
    event = events[0]
    velocity = robot.com_velocity(event.q, event.v)
    momentum = robot.angular_momentum(event.q, event.v)
    try:
        desired = exact_momentum(
            robot, event.q, event.v, controller.plan.target.theta_td, controller.planner
        )
    except PinhopError:
        desired = math.nan
    return {
        "liftoff": True,
        "t": event.t,
        "direction_error_deg": math.degrees(math.atan2(velocity[1], velocity[0])) - PHI_D_DEG,
        "momentum": momentum,
        "desired_momentum": desired,
        "momentum_error": (momentum - desired) / desired,
        "d": controller.d,
    }


def _fig3(plan, sweeps: dict[str, list[SweepPoint]], out: Path) -> Path:
    """t_f(d) of both rules over the physical range, the feasible d, d_C and the range's stops."""
    fig = Figure(figsize=(8.0, 5.5), layout="constrained")
    ax = fig.subplots()
    styles = {"exact": ("C0", "exact L_d"), "eq16": ("C1", "L_d of (16)")}
    stops = []
    for rule, points in sweeps.items():
        color, name = styles[rule]
        solved = [p for p in points if p.liftoff is not None]
        ax.plot([p.d for p in solved], [p.t_f for p in solved], "-", color=color, label=name)
        ok = [p for p in solved if p.feasible]
        ax.plot([p.d for p in ok], [p.t_f for p in ok], "o", color=color, markersize=3)
        bad = [p for p in solved if not p.feasible]
        ax.plot([p.d for p in bad], [p.t_f for p in bad], "x", color=color, markersize=4)
        for span in physical_ranges(points):
            ax.axvline(span.low, color=color, linestyle=":", linewidth=0.8)
            ax.axvline(span.high, color=color, linestyle=":", linewidth=0.8)
            stops.append(
                f"{name}: d in [{span.low:+.2f}, {span.high:+.2f}] m\n"
                f"  below: {span.low_stop}\n  above: {_wrap(span.high_stop)}"
            )
    ax.text(0.01, 0.01, "\n".join(stops), transform=ax.transAxes, fontsize="x-small", va="bottom")
    ax.plot(
        [plan.d],
        [plan.t_f],
        "*",
        color="C2",
        markersize=12,
        label=f"d_C = {plan.d:.3f} m ({plan.limit})",
    )
    ax.plot([], [], "ko", markersize=3, label="feasible (torque, singular margin)")
    ax.plot([], [], "kx", markersize=4, label="x_lo physical, U_d infeasible")
    ax.set_xlabel("d [m]")
    ax.set_ylabel("t_f [s]")
    ax.set_title("Fig. 3: flight time against d where (13) has a physical solution")
    ax.legend(fontsize="x-small", loc="upper right")
    return save_figure(fig, out / "fig3_flight_time.png")


def _wrap(text: str, width: int = 70) -> str:
    """Break a line of text at spaces into lines of at most ``width`` characters."""
    words, lines = text.split(), [""]
    for word in words:
        if len(lines[-1]) + len(word) + 1 > width and lines[-1]:
            lines.append("")
        lines[-1] = f"{lines[-1]} {word}".strip()
    return "\n    ".join(lines)


def _figures(robot, plan, sweeps, controller, trajectory, t_lo: float, out: Path) -> list[Path]:
    stance = trajectory.t <= t_lo
    q, t = trajectory.q[stance], trajectory.t[stance]
    paths = [_fig3(plan, sweeps, out)]

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.subplots()
    plot_com_path(robot, q, ax=ax)
    foot = q[0, 0]
    ends = np.array([0.0, 1.2])
    ax.plot(
        foot + plan.d + ends * math.cos(plan.target.phi_d),
        ends * math.sin(plan.target.phi_d),
        ":",
        color="C2",
        label="line l",
    )
    ax.plot([foot], [0.0], "ks", label="foot O")
    ax.legend(fontsize="small")
    ax.set_title("Fig. 4: CoM during the stance")
    paths.append(save_figure(fig, out / "fig4_com_path.png"))

    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.subplots()
    momentum = [
        robot.angular_momentum(qk, vk) for qk, vk in zip(q, trajectory.v[stance], strict=True)
    ]
    desired = []
    for qk, vk in zip(q, trajectory.v[stance], strict=True):
        try:
            desired.append(exact_momentum(robot, qk, vk, plan.target.theta_td, controller.planner))
        except PinhopError:
            desired.append(math.nan)  # no touchdown in theta_td from this state
    ax.plot(t, momentum, label="L")
    ax.plot(t, desired, label="L_d (if lift-off now)")
    ax.axvline(t_lo, color="0.5", linestyle="--", label="lift-off")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[kg m^2/s]")
    ax.set_title("Fig. 5: angular momentum about the CoM")
    ax.legend(fontsize="small")
    paths.append(save_figure(fig, out / "fig5_momentum.png"))

    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    ax = fig.subplots()
    plot_frames(robot, q, t=t, count=10, com=True, ax=ax)
    ax.set_title("Fig. 6: frames of the stance until lift-off")
    paths.append(save_figure(fig, out / "fig6_frames.png"))
    return paths


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"), help="output folder")
    parser.add_argument("--torque-limit", type=float, default=None, help="elbow limit [N m]")
    parser.add_argument("--perturbed", type=int, default=0, help="seeded perturbed starts")
    parser.add_argument("--seed", type=int, default=2026, help="seed of the perturbed starts")
    parser.add_argument("--step", type=float, default=0.01, help="d-scan step of Fig. 3 [m]")
    parser.add_argument("--viewer", action="store_true", help="play it in meshcat's web viewer")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    robot = (
        load_acrobot()
        if args.torque_limit is None
        else load_acrobot(params=AcrobotParams(torque_limit=args.torque_limit))
    )
    phi_d = math.radians(PHI_D_DEG)
    theta_td = tuple(math.radians(x) for x in THETA_TD_DEG)

    print(f"planning: phi_d = {PHI_D_DEG} deg, theta_td = {THETA_TD_DEG} deg (ours)")
    scan = np.round(np.arange(-0.6, 0.6 + 1e-9, args.step), 10)
    print(f"  on the d-scan of [-0.6, 0.6] m at {args.step} m ({len(scan)} offsets), exact L_d")
    plan = plan_liftoff(robot, phi_d, theta_td, ds=scan)
    x = plan.liftoff
    print(
        f"  d_C = {plan.d:.4f} m ({plan.limit}), t_f = {plan.t_f:.4f} s, L_d = "
        f"{plan.desired_momentum:.4f} kg m^2/s, U_dC {plan.arc.duration:.4f} s ({plan.arc.stop})"
    )

    print("simulating the nominal stance, lift-off and hand-over flight")
    controller = LiftoffController(robot, plan, replan=False)
    q0, v0 = plan.arc.start
    trajectory = simulate(
        robot, controller, q0, v0, t_end=plan.arc.duration + plan.t_f + 0.05, mu=math.inf
    )
    nominal = _liftoff_metrics(robot, controller, trajectory)
    t_lo = nominal["t"]
    stance = trajectory.t <= t_lo
    touchdowns = trajectory.events_of("touchdown")
    print(
        f"  lift-off after {t_lo:.4f} s: direction error {nominal['direction_error_deg']:.2e} deg, "
        f"L error {100 * nominal['momentum_error']:.2e} %"
    )

    print("the same d-scan with L_d of (16) (Fig. 3)")
    sweeps = {
        "exact": plan.sweep,
        "eq16": [
            evaluate_offset(
                robot,
                plan.target,
                float(d),
                controller.planner,
                LiftoffSettings(momentum_rule="eq16"),
            )
            for d in scan
        ],
    }
    ranges = {}
    for rule, points in sweeps.items():
        ranges[rule] = [
            {"low": r.low, "high": r.high, "low_stop": r.low_stop, "high_stop": r.high_stop}
            for r in physical_ranges(points)
        ]
        for r in ranges[rule]:
            print(
                f"  {rule}: physical x_lo for d in [{r['low']:+.2f}, {r['high']:+.2f}] m; below: "
                f"{r['low_stop']}; above: {r['high_stop']}"
            )
    needed = stance_friction(robot, controller, trajectory, t_lo)
    friction = {
        "max_ratio_above_5pct_weight": needed.max_ratio_loaded,
        "lam_z_first_slip_mu1": needed.lam_z_first_slip,
        "lam_x_at_liftoff": needed.lam_x_at_liftoff,
    }
    paths = _figures(robot, plan, sweeps, controller, trajectory, t_lo, args.out)

    perturbed = []
    if args.perturbed:
        print(f"perturbed starts: {args.perturbed} seeded, re-planning and fixed-d baseline")
        starts = perturbed_starts(q0, v0, args.perturbed, args.seed)
        for k, (q_start, v_start) in enumerate(starts):
            row = {}
            for name, replan in (("replan", True), ("baseline", False)):
                runner = LiftoffController(robot, plan, replan=replan)
                try:
                    run = simulate(
                        robot,
                        runner,
                        q_start,
                        v_start,
                        t_end=0.6,
                        mu=math.inf,
                        stop_after=("touchdown",),
                    )
                    row[name] = _liftoff_metrics(robot, runner, run)
                except PinhopError as exc:
                    row[name] = {"liftoff": False, "error": str(exc)}
            perturbed.append(row)
            print(f"  start {k}: " + "; ".join(f"{n} {_short(m)}" for n, m in row.items()))
        for name in ("replan", "baseline"):
            hits = sum(
                1
                for row in perturbed
                if row[name].get("liftoff")
                and abs(row[name]["direction_error_deg"]) < 0.5
                and abs(row[name]["momentum_error"]) < 0.02
            )
            print(f"  {name}: {hits}/{len(perturbed)} within 0.5 deg and 2 %")

    summary = {
        "phi_d_deg": PHI_D_DEG,
        "theta_td_deg_ours": THETA_TD_DEG,
        "torque_limit": robot.torque_limit,
        "d_C": plan.d,
        "d_C_limit": plan.limit,
        "x_lo": {"theta_deg": np.degrees(x.q[2:]).tolist(), "theta_dot": x.v[2:].tolist()},
        "t_f": plan.t_f,
        "L_d_exact": plan.desired_momentum,
        "L_d_eq16": x.momentum_eq16,
        "c_lo_at_liftoff": x.torque,
        "arc_duration": plan.arc.duration,
        "arc_stop": plan.arc.stop,
        "nominal": nominal,
        "peak_stance_torque": float(np.abs(trajectory.tau[stance]).max()),
        "touchdown_theta_deg": np.degrees(touchdowns[0].q[2:]).tolist() if touchdowns else None,
        "friction": friction,
        "physical_ranges": ranges,
        "sweep": {
            rule: [
                {"d": p.d, "t_f": p.t_f, "peak_torque": p.peak_torque, "limit": p.limit}
                for p in points
                if p.liftoff is not None
            ]
            for rule, points in sweeps.items()
        },
        "perturbed": perturbed,
        "figures": [str(p) for p in paths],
    }
    (args.out / "liftoff_summary.json").write_text(json.dumps(summary, indent=2, default=float))
    print(f"wrote {len(paths)} figures and liftoff_summary.json to {args.out}")
    if args.viewer:
        play_live(robot, trajectory, repeat=None)
    return summary


def _short(metrics: dict) -> str:
    if not metrics.get("liftoff"):
        return "no clean lift-off"
    return (
        f"dir {metrics['direction_error_deg']:+.3f} deg, L {100 * metrics['momentum_error']:+.2f} %"
    )


if __name__ == "__main__":
    main()
