"""The ``pinhop`` command.

``pinhop demo --out DIR`` (also plain ``pinhop`` and ``python -m pinhop``): a passive drop of the
acrobot that touches down, rocks on its foot and falls over; prints the hybrid events and
writes the CoM plot ``demo_com.png`` and the meshcat animation ``demo.html`` to DIR.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pinhop.errors import PinhopError

__all__ = ["main"]


class _Passive:
    """Zero elbow torque in every phase."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


def run_demo(out: Path) -> Path:
    """Passive drop-and-fall: simulate, print the events, plot the CoM. Returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pinhop.model import load_acrobot
    from pinhop.simulate import simulate
    from pinhop.viz import write_trajectory_html

    robot = load_acrobot()
    q0 = np.array([0.0, 0.3, 1.3, 1.0])
    v0 = np.array([0.3, 0.0, 0.5, 0.0])
    print(f"passive drop from foot height {q0[1]} m, theta = ({q0[2]:.2f}, {q0[3]:.2f}) rad")
    traj = simulate(robot, _Passive(), q0, v0, 3.0, phase="flight", mu=1.0, progress=print)
    com = np.array([robot.com(q) for q in traj.q])
    out.mkdir(parents=True, exist_ok=True)
    fig, (ax_path, ax_time) = plt.subplots(1, 2, figsize=(10, 4))
    ax_path.plot(com[:, 0], com[:, 1], label="CoM path")
    for q in traj.sample(np.linspace(0.0, traj.t_end, 8))[0]:
        pts = robot.points(q)
        ax_path.plot(pts[:, 0], pts[:, 1], "k-", lw=1, alpha=0.5)
    ax_path.axhline(0.0, color="0.4", lw=1)
    ax_path.set(xlabel="x [m]", ylabel="z [m]", aspect="equal", title="CoM and frames")
    ax_time.plot(traj.t, com[:, 1], label="CoM height z")
    for event in traj.events:
        ax_time.axvline(event.t, color="r", ls=":", lw=1)
        ax_time.annotate(event.kind, (event.t, com[:, 1].max()), rotation=90, fontsize=8)
    ax_time.set(xlabel="t [s]", ylabel="z_com [m]", title="CoM height (events dotted)")
    fig.tight_layout()
    path = out / "demo_com.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    print(f"wrote {path}")
    html = write_trajectory_html(robot, traj, out / "demo.html", title="pinhop demo: passive drop")
    print(f"wrote {html} (open it in a browser: a self-contained meshcat animation)")
    return path


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pinhop", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")
    demo = sub.add_parser("demo", help="passive drop-and-fall simulation")
    for p in (parser, demo):
        p.add_argument("--out", type=Path, default=Path("out"), help="output folder (default out/)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``pinhop`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    try:
        run_demo(args.out)
    except PinhopError as exc:
        print(f"pinhop: error: {exc}", file=sys.stderr)
        return 2
    return 0
