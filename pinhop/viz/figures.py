"""Matplotlib figures of acrobot motions: stroboscopic frames, CoM path, joint angles.

Headless by construction: figures are ``matplotlib.figure.Figure`` objects drawn on the Agg
canvas, never pyplot windows, so nothing here needs a display or changes pyplot's state. All
plots use the conventions of shared/DESIGN.md: the sagittal x-z plane with x to the right and
z up (metres, equal axes), theta1 absolute and theta2 relative, both counter-clockwise, shown
in degrees.

Each plot function draws into ``ax`` if given, else into a new figure, and returns the axes;
:func:`trajectory_figure` composes the three for a simulated ``Trajectory``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from pinhop.errors import FigureError
from pinhop.robot.model import NQ, Acrobot
from pinhop.sim.trajectory import Trajectory

__all__ = [
    "FigureError",
    "PhaseNames",
    "frame_indices",
    "phase_colors",
    "plot_angles",
    "plot_com_path",
    "plot_frames",
    "save_figure",
    "trajectory_figure",
]

LINK1_COLOR = "#2659cc"
LINK2_COLOR = "#e6731a"
GROUND_COLOR = "#808080"
PhaseNames = Sequence[str] | NDArray[np.str_]
"""A phase name per sample: a list, or ``Trajectory.phase``."""
_PALETTE = ("#1f77b4", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def _check_q(q: np.ndarray) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != NQ or q.shape[0] == 0:
        raise FigureError(f"q.shape={q.shape}, expected (N, {NQ}) = (x, z, theta1, theta2)")
    return q


def _check_phase(phase: PhaseNames | None, n: int) -> list[str] | None:
    if phase is None:
        return None
    names = [str(name) for name in phase]
    if len(names) != n:
        raise FigureError(f"len(phase)={len(names)}, expected {n} phase names")
    return names


def _axes(ax: Axes | None, size: tuple[float, float]) -> Axes:
    return Figure(figsize=size, layout="constrained").add_subplot() if ax is None else ax


def phase_colors(phase: Sequence[str]) -> dict[str, str]:
    """A colour per phase name, in order of first appearance."""
    names = list(dict.fromkeys(str(name) for name in phase))
    return {name: _PALETTE[k % len(_PALETTE)] for k, name in enumerate(names)}


def _phase_runs(phase: Sequence[str]) -> list[tuple[str, int, int]]:
    """Maximal runs of one phase as (name, first index, last index)."""
    runs, start = [], 0
    for k in range(1, len(phase) + 1):
        if k == len(phase) or phase[k] != phase[start]:
            runs.append((phase[start], start, k - 1))
            start = k
    return runs


def _draw_ground(ax: Axes, x_low: float, x_high: float) -> None:
    ax.axhline(0.0, color=GROUND_COLOR, linewidth=1.5, zorder=0)
    ax.fill_between([x_low, x_high], -0.08, 0.0, color=GROUND_COLOR, alpha=0.25, linewidth=0)


def frame_indices(n: int, count: int, t: np.ndarray | None = None) -> np.ndarray:
    """Indices of ``count`` frames evenly spaced in time (or in index without t)."""
    if count < 1:
        raise FigureError(f"count={count}, expected at least 1 frame")
    if t is None:
        return np.unique(np.linspace(0, n - 1, min(count, n)).round().astype(int))
    t = np.asarray(t, dtype=float)
    if t.shape != (n,):
        raise FigureError(f"t.shape={t.shape}, expected ({n},) sample times [s]")
    targets = np.linspace(t[0], t[-1], count)
    return np.unique(np.clip(np.searchsorted(t, targets), 0, n - 1))


def plot_frames(
    robot: Acrobot,
    q: np.ndarray,
    *,
    t: np.ndarray | None = None,
    count: int = 12,
    com: bool = False,
    ax: Axes | None = None,
) -> Axes:
    """Stroboscopic line drawing of the robot (the paper's Figs. 6, 8, 9).

    Args:
        robot: the acrobot (its kinematics place the links).
        q: configurations (N, 4) [m, m, rad, rad].
        t: sample times (N,) [s]; frames are then evenly spaced in time, else in index.
        count: number of frames drawn; later frames are drawn darker.
        com: also draw the whole CoM path (dashed) and the CoM of each frame (crosses).
        ax: axes to draw into; default a new figure.

    Returns:
        The axes; each frame is three Line2D (link 1, link 2, the foot and elbow dots), then
        the CoM path and crosses if asked, then the ground line.
    """
    q = _check_q(q)
    ax = _axes(ax, (8.0, 4.0))
    indices = frame_indices(len(q), count, t)
    points = np.array([robot.points(q[k]) for k in indices])  # (F, 3, 2)
    for j, p in enumerate(points):
        alpha = 0.25 + 0.75 * (j + 1) / len(points)
        ax.plot(p[:2, 0], p[:2, 1], color=LINK1_COLOR, alpha=alpha, linewidth=2.0)
        ax.plot(p[1:, 0], p[1:, 1], color=LINK2_COLOR, alpha=alpha, linewidth=2.0)
        ax.plot(p[:2, 0], p[:2, 1], "o", color="black", alpha=alpha, markersize=2.5)
    if com:
        path = np.array([robot.com(q_k) for q_k in q])
        ax.plot(path[:, 0], path[:, 1], "--", color="black", linewidth=1.0, label="CoM")
        ax.plot(path[indices, 0], path[indices, 1], "x", color="black", markersize=5)
        ax.legend(loc="best", fontsize="small")
    _draw_ground(ax, points[..., 0].min() - 0.3, points[..., 0].max() + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    return ax


def plot_com_path(
    robot: Acrobot,
    q: np.ndarray,
    *,
    phase: PhaseNames | None = None,
    ax: Axes | None = None,
) -> Axes:
    """Path of the centre of mass in the x-z plane (the paper's Figs. 4 and 10).

    Args:
        robot: the acrobot.
        q: configurations (N, 4).
        phase: phase name per sample; each run of a phase is drawn in its colour.
        ax: axes to draw into; default a new figure.

    Returns:
        The axes.
    """
    q = _check_q(q)
    phase = _check_phase(phase, len(q))
    ax = _axes(ax, (8.0, 3.0))
    com = np.array([robot.com(q_k) for q_k in q])
    if phase is None:
        ax.plot(com[:, 0], com[:, 1], color="black", label="CoM")
    else:
        colors, labelled = phase_colors(phase), set()
        for name, first, last in _phase_runs(phase):
            label = None if name in labelled else name
            labelled.add(name)
            segment = com[first : last + 2]  # joined to the next run's first point
            ax.plot(segment[:, 0], segment[:, 1], color=colors[name], label=label)
        ax.legend(loc="best", fontsize="small")
    _draw_ground(ax, com[:, 0].min() - 0.3, com[:, 0].max() + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("CoM x [m]")
    ax.set_ylabel("CoM z [m]")
    return ax


def plot_angles(
    t: np.ndarray,
    q: np.ndarray,
    *,
    phase: PhaseNames | None = None,
    ax: Axes | None = None,
) -> Axes:
    """theta1 and theta2 against time, in degrees (the paper's Fig. 7), phases shaded.

    Args:
        t: sample times (N,) [s].
        q: configurations (N, 4) [m, m, rad, rad].
        phase: phase name per sample; each run is shaded in its colour.
        ax: axes to draw into; default a new figure.

    Returns:
        The axes; its first two lines are theta1 and theta2 [deg].
    """
    q = _check_q(q)
    t = np.asarray(t, dtype=float)
    if t.shape != (len(q),):
        raise FigureError(f"t.shape={t.shape}, expected ({len(q)},) sample times [s]")
    phase = _check_phase(phase, len(q))
    ax = _axes(ax, (8.0, 3.0))
    ax.plot(t, np.degrees(q[:, 2]), color=LINK1_COLOR, label="θ1 [deg]")
    ax.plot(t, np.degrees(q[:, 3]), color=LINK2_COLOR, label="θ2 [deg] (relative)")
    if phase is not None:
        colors, labelled = phase_colors(phase), set()
        for name, first, last in _phase_runs(phase):
            end = t[min(last + 1, len(t) - 1)]
            label = None if name in labelled else name
            labelled.add(name)
            ax.axvspan(t[first], end, color=colors[name], alpha=0.12, linewidth=0, label=label)
    ax.legend(loc="best", fontsize="small")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("angle [deg]")
    return ax


def trajectory_figure(robot: Acrobot, trajectory: Trajectory, *, count: int = 12) -> Figure:
    """Frames, CoM path and angles of a simulated ``Trajectory`` (t, q, phase) in one figure."""
    figure = Figure(figsize=(9.0, 9.0), layout="constrained")
    frames, com, angles = figure.subplots(3, 1, height_ratios=(1.4, 1.0, 1.0))
    plot_frames(robot, trajectory.q, t=trajectory.t, count=count, ax=frames)
    plot_com_path(robot, trajectory.q, phase=trajectory.phase, ax=com)
    plot_angles(trajectory.t, trajectory.q, phase=trajectory.phase, ax=angles)
    return figure


def save_figure(figure: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Save a figure (format from the suffix, e.g. .png), creating its folder; the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=dpi)
    return path
