"""Figures of a gait run, numbered as the paper's (Figs. 3-10), written as PNG files.

Each figure is drawn from what the run actually did (its trajectory and events), except
Fig. 3, which is the planned stance. The first cycle supplies the phase figures.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from pinhop.errors import PinhopError
from pinhop.figures import plot_angles, plot_com_path, plot_frames, save_figure
from pinhop.gait import GaitResult
from pinhop.model import Acrobot

__all__ = ["write_gait_figures", "write_gait_outputs"]


def _window(result: GaitResult, name: str, cycle: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(t, q) sampled at 1 ms over one sub-phase ("phase_b", "liftoff", "flight", "phase_a")."""
    metrics = result.cycles[cycle]
    bounds = {
        "phase_b": (metrics.t_start, _sub_phase_start(result, "liftoff", metrics.t_start)),
        "liftoff": (_sub_phase_start(result, "liftoff", metrics.t_start), metrics.t_liftoff),
        "flight": (metrics.t_liftoff, metrics.t_touchdown),
        "phase_a": (metrics.t_touchdown, metrics.t_end),
    }[name]
    if not all(math.isfinite(b) for b in bounds) or bounds[1] <= bounds[0]:
        return np.empty(0), np.empty((0, 4))
    t = np.linspace(bounds[0], bounds[1], max(2, int((bounds[1] - bounds[0]) / 1e-3)))
    return t, result.trajectory.sample(t)[0]


def _sub_phase_start(result: GaitResult, name: str, after: float) -> float:
    starts = [t for t, n in result.sub_phases if n == name and t >= after]
    return min(starts) if starts else math.nan


def _fig3(result: GaitResult) -> Figure:
    """The planned stance (phase B, then the lift-off stance): torque and contact force.

    The paper's Fig. 3 is the t_f(d) sweep of section 3; the gait's stance is planned by
    forward shooting from x_eq instead (:mod:`pinhop.control.phase_b_forward`).
    """
    plan = result.plan.phase_b
    figure = Figure(figsize=(6.0, 4.5), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    top.plot(plan.times, [plan.torque(t) for t in plan.times], color="C2", label="planned τ")
    top.set(ylabel="τ [N m]", title="Fig. 3 (ours): planned stance from x_eq to the lift-off")
    forces = plan.forces
    bottom.plot(plan.times, forces[:, 1], color="C0", label="λz")
    bottom.plot(plan.times, np.abs(forces[:, 0]), color="C1", label="|λx|")
    bottom.axhline(plan.lambda_min, color="C0", ls=":", label="λ_min")
    for ax in (top, bottom):
        ax.axvline(plan.t_pl, color="0.5", ls="--", label="x_pl (phase B ends)")
    bottom.set(xlabel="t from x_eq [s]", ylabel="force [N]")
    top.legend(fontsize="small")
    bottom.legend(fontsize="small")
    return figure


def _fig4(robot: Acrobot, result: GaitResult) -> Figure:
    _, q = _window(result, "liftoff")
    figure = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = figure.subplots()
    plot_com_path(robot, q, ax=ax)
    phi = result.plan.targets.phi_d
    com = robot.com(q[-1])
    reach = np.linspace(0.0, 0.5, 2)
    ax.plot(
        com[0] + reach * math.cos(phi),
        com[1] + reach * math.sin(phi),
        ":",
        color="C3",
        label=f"φd = {math.degrees(phi):.0f} deg at the lift-off",
    )
    ax.legend(fontsize="small")
    ax.set_title("Fig. 4: CoM during the lift-off stance")
    return figure


def _fig5(robot: Acrobot, result: GaitResult) -> Figure:
    from pinhop.control.flight_plan import exact_momentum

    t, q = _window(result, "liftoff")
    _, v = result.trajectory.sample(t)
    targets = result.plan.targets
    planner = targets.flight_planner(robot)
    stride = max(1, len(t) // 60)
    momentum = np.array([robot.angular_momentum(qk, vk) for qk, vk in zip(q, v, strict=True)])
    desired = []
    for qk, vk in zip(q[::stride], v[::stride], strict=True):
        try:
            desired.append(exact_momentum(robot, qk, vk, targets.theta_td, planner))
        except PinhopError:  # no touchdown in theta_td from this state: no L_d there
            desired.append(math.nan)
    figure = Figure(figsize=(6.0, 3.5), layout="constrained")
    ax = figure.subplots()
    ax.plot(t, momentum, label="L (about the CoM)")
    ax.plot(t[::stride], desired, "--", label="L_d (exact, for a lift-off here)")
    ax.set(xlabel="t [s]", ylabel="[kg m^2/s]", title="Fig. 5: L and L_d in the lift-off stance")
    ax.legend(fontsize="small")
    return figure


def _frames(
    robot: Acrobot, result: GaitResult, windows: tuple[tuple[str, int], ...], title: str
) -> Figure:
    """Stroboscopic frames over consecutive (sub-phase, cycle) windows."""
    figure = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = figure.subplots()
    parts = [_window(result, name, cycle) for name, cycle in windows]
    t = np.concatenate([p[0] for p in parts])
    q = np.concatenate([p[1] for p in parts])
    plot_frames(robot, q, t=t, count=14, com=True, ax=ax)
    ax.set_title(title)
    return figure


def _fig7(result: GaitResult) -> Figure:
    t, q = _window(result, "flight")
    figure = Figure(figsize=(6.0, 3.5), layout="constrained")
    ax = figure.subplots()
    plot_angles(t, q, ax=ax)
    theta_td = np.degrees(result.plan.targets.theta_td)
    ax.axhline(theta_td[0], color="C0", ls=":", label="θ1_td")
    ax.axhline(theta_td[1], color="C1", ls=":", label="θ2_td")
    ax.legend(fontsize="small")
    ax.set_title("Fig. 7: angles in flight (references dotted)")
    return figure


def _fig10(robot: Acrobot, result: GaitResult) -> Figure:
    traj = result.trajectory
    figure = Figure(figsize=(10.0, 3.5), layout="constrained")
    ax = figure.subplots()
    plot_com_path(robot, traj.q, phase=list(result.sample_labels()), ax=ax)
    ax.set_title(f"Fig. 10: CoM over {len(result.cycles)} cycles of continuous hopping")
    return figure


def write_gait_figures(robot: Acrobot, result: GaitResult, out: str | Path) -> list[Path]:
    """Write Figs. 3-10 of a gait run into ``out`` as PNG; returns their paths."""
    out = Path(out)
    next_b = 1 if len(result.cycles) > 1 else 0  # phase A of a cycle is followed by the next B
    figures = {
        "fig03_planned_stance.png": _fig3(result),
        "fig04_liftoff_com.png": _fig4(robot, result),
        "fig05_momentum.png": _fig5(robot, result),
        "fig06_liftoff_frames.png": _frames(
            robot, result, (("liftoff", 0),), "Fig. 6: lift-off stance"
        ),
        "fig07_flight_angles.png": _fig7(result),
        "fig08_flight_frames.png": _frames(robot, result, (("flight", 0),), "Fig. 8: flight"),
        "fig09_touchdown_frames.png": _frames(
            robot, result, (("phase_a", 0), ("phase_b", next_b)), "Fig. 9: phases A, then B"
        ),
        "fig10_gait_com.png": _fig10(robot, result),
    }
    return [save_figure(figure, out / name) for name, figure in figures.items()]


def write_gait_outputs(robot: Acrobot, result: GaitResult, out: str | Path) -> list[Path]:
    """Everything a gait run leaves for the user in ``out``: ``summary.json`` (per-cycle
    metrics), ``trajectory.npz``, Figs. 3-10 (PNG) and ``gait.html`` (meshcat animation)."""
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
