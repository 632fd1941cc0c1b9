"""Figures and files of a gait run (PNG figures, ``summary.json``, ``trajectory.npz``, the
meshcat animation), all drawn from what the run actually did beside what the plan said.

- Fig. 10 (the paper's): the CoM over every cycle, coloured by phase;
- the stance contact force with the friction cone: |lam_x| / lam_z against the world's mu
  and the planning margin, lam_z against lam_min;
- planned and simulated angles and torque over the first cycle;
- stroboscopic frames of the first cycle's phase B, flight and phase A (the paper's Figs. 6,
  8 and 9 for this gait).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pinhop.gait import GaitResult
from pinhop.robot.model import Acrobot
from pinhop.viz.figures import plot_com_path, plot_frames, save_figure

__all__ = ["write_gait_figures", "write_gait_outputs"]

_MODE_NAMES = {"B": "phase B", "F": "flight", "A": "phase A", "rest": "rest"}


def _first_cycle(result: GaitResult) -> tuple[float, float]:
    cycle = result.cycles[0]
    return cycle.t_start, cycle.t_end


def _planned(robot: Acrobot, result: GaitResult) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plan's (t, theta (n, 2), tau) laid on the first cycle's actual phase start times."""
    plan, cycle = result.plan, result.cycles[0]
    starts = {"B": cycle.t_start, "F": cycle.t_liftoff, "A": cycle.t_touchdown}
    ts, thetas, taus = [], [], []
    for name, start in starts.items():
        if not np.isfinite(start):
            continue
        s = np.linspace(0.0, plan.durations[name], 200)
        ts.append(start + s)
        thetas.append(plan.state(name, s)[:, :2])
        taus.append(np.asarray(plan.torque(name, s)))
    return np.concatenate(ts), np.vstack(thetas), np.concatenate(taus)


def _contact(result: GaitResult) -> Figure:
    traj = result.trajectory
    stance = traj.phase == "stance"
    lam = traj.lam
    mu = result.world.mu
    margin = result.plan.settings.friction_margin * result.plan.command.mu
    pressed = stance & (lam[:, 1] > 0)
    ratio = np.where(pressed, np.abs(lam[:, 0]) / np.maximum(lam[:, 1], 1e-12), np.nan)
    figure = Figure(figsize=(10.0, 5.0), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    top.plot(traj.t, ratio, color="C1", lw=0.8, label="|λx| / λz (stance)")
    top.axhline(mu, color="C3", label=f"world's μ = {mu:g}")
    top.axhline(margin, color="C3", ls=":", label=f"planning margin {margin:g}")
    top.set(ylabel="[-]", ylim=(0.0, 1.2 * mu), title="Stance contact force against the cone")
    top.legend(fontsize="small", loc="upper right")
    bottom.plot(traj.t, np.where(stance, lam[:, 1], np.nan), color="C0", lw=0.8, label="λz")
    bottom.plot(traj.t, np.where(stance, lam[:, 0], np.nan), color="C2", lw=0.8, label="λx")
    lam_min = result.plan_report["lambda_min"]
    bottom.axhline(lam_min, color="C0", ls=":", label=f"λ_min = {lam_min:.2f} N")
    bottom.set(xlabel="t [s]", ylabel="[N]")
    bottom.legend(fontsize="small", loc="upper right")
    return figure


def _angles(robot: Acrobot, result: GaitResult) -> Figure:
    t0, t1 = _first_cycle(result)
    traj = result.trajectory
    inside = (traj.t >= t0) & (traj.t <= t1)
    tp, thp, taup = _planned(robot, result)
    figure = Figure(figsize=(8.0, 5.5), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    for k, name in enumerate(("θ1", "θ2")):
        top.plot(traj.t[inside], np.degrees(traj.q[inside, 2 + k]), color=f"C{k}", label=name)
        top.plot(tp, np.degrees(thp[:, k]), ":", color=f"C{k}", label=f"{name} planned")
    top.set(ylabel="[deg]", title="First cycle: planned (dotted) and simulated angles")
    top.legend(fontsize="small", ncol=2)
    bottom.plot(traj.t[inside], traj.tau[inside], color="C2", lw=0.8, label="τ applied")
    bottom.plot(tp, taup, ":", color="k", lw=0.8, label="τ planned")
    bottom.set(xlabel="t [s]", ylabel="[N m]")
    bottom.legend(fontsize="small")
    return figure


def _frames(robot: Acrobot, result: GaitResult, start: float, end: float, title: str) -> Figure:
    figure = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = figure.subplots()
    if np.isfinite(start) and np.isfinite(end) and end > start:
        t = np.linspace(start, end, 200)
        plot_frames(robot, result.trajectory.sample(t)[0], t=t, count=12, com=True, ax=ax)
    ax.set_title(title)
    return figure


def _fig10(robot: Acrobot, result: GaitResult) -> Figure:
    traj = result.trajectory
    figure = Figure(figsize=(10.0, 3.5), layout="constrained")
    ax = figure.subplots()
    plot_com_path(robot, traj.q, phase=list(result.sample_labels()), ax=ax)
    cycles = len(result.cycles)
    ax.set_title(
        f"Fig. 10: CoM over {cycles} cycles of continuous hopping "
        f"(step {result.plan.command.step:g} m, μ = {result.world.mu:g})"
    )
    return figure


def write_gait_figures(robot: Acrobot, result: GaitResult, out: str | Path) -> list[Path]:
    """Write the run's figures into ``out`` as PNG; returns their paths."""
    out = Path(out)
    cycle = result.cycles[0]
    figures = {
        "fig10_gait_com.png": _fig10(robot, result),
        "gait_contact.png": _contact(result),
        "gait_angles.png": _angles(robot, result),
        "fig06_phase_b_frames.png": _frames(
            robot, result, cycle.t_start, cycle.t_liftoff, "Fig. 6 (ours): phase B to the release"
        ),
        "fig08_flight_frames.png": _frames(
            robot, result, cycle.t_liftoff, cycle.t_touchdown, "Fig. 8 (ours): flight"
        ),
        "fig09_phase_a_frames.png": _frames(
            robot, result, cycle.t_touchdown, cycle.t_end, "Fig. 9 (ours): phase A and the rest"
        ),
    }
    return [save_figure(figure, out / name) for name, figure in figures.items()]


def write_gait_outputs(robot: Acrobot, result: GaitResult, out: str | Path) -> list[Path]:
    """Everything a gait run leaves in ``out``: ``summary.json`` (per-cycle metrics and how the
    run ended), ``trajectory.npz``, the figures (PNG) and ``gait.html`` (meshcat)."""
    from pinhop.viz import write_trajectory_html

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    summary = out / "summary.json"
    summary.write_text(json.dumps(result.summary(), indent=2, default=float))
    trajectory = out / "trajectory.npz"
    result.trajectory.save(trajectory)
    figures = write_gait_figures(robot, result, out)
    html = write_trajectory_html(robot, result.trajectory, out / "gait.html", title="pinhop gait")
    return [summary, trajectory, *figures, html]
