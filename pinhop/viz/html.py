"""Self-contained HTML animations of a trajectory: meshcat's static HTML with the side camera set
(:mod:`pinhop.viz`).
"""

from __future__ import annotations

import base64
import math
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from pinhop.robot.model import Acrobot
from pinhop.viz.scene import _frame_view, _NodeState, _resample, _Scene

__all__ = ["write_html", "write_trajectory_html"]


# ---------------------------------------------------------------------------- HTML animation
class _CommandRecorder:
    """A meshcat window that records the packed commands instead of sending them to a server."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []

    def send(self, command: Any) -> None:
        import umsgpack

        self.commands.append(umsgpack.packb(command.lower()))


_HTML = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
function pinhop_command(packed) {{
  viewer.handle_command_bytearray(Uint8Array.from(atob(packed), (c) => c.charCodeAt(0)));
}}
{commands}
</script>
</body>
</html>
"""


def _write_animation(anim: Any, vis: Any, frame: int, states: dict[str, _NodeState]) -> None:
    with anim.at_frame(vis, frame) as keyframe:
        for node, state in states.items():
            target = keyframe[node]
            if state.matrix is not None:
                target.set_transform(state.matrix)
            if state.scale is not None:
                target.set_property("scale", "vector3", list(state.scale))
            if state.visible is not None:
                target.set_property("visible", "bool", state.visible)


def write_html(
    robot: Acrobot,
    t: np.ndarray,
    q: np.ndarray,
    path: str | Path,
    lam: np.ndarray | None = None,
    phase: Sequence[str] | None = None,
    fps: float = 30.0,
    *,
    loop: bool = True,
    follow: bool | None = None,
    force_scale: float | None = None,
    title: str = "pinhop",
) -> Path:
    """Write a self-contained, offline meshcat HTML animation of a trajectory.

    Args:
        robot: the acrobot whose visual geometry is drawn.
        t: sample times (N,), non-decreasing [s].
        q: configurations (N, 4) = (x, z, theta1, theta2) [m, m, rad, rad].
        path: the HTML file to write (its folder is created).
        lam: contact force of the ground on the robot (N, 2) [N], drawn as an arrow from the
            foot (zero: no arrow, as in flight); None draws no arrow at all.
        phase: phase name of each sample (e.g. "stance", "flight"), shown as a label.
        fps: animation frame rate [1/s]; the trajectory is resampled at it (q and lam
            linearly, the phase held), so the file has floor((t[-1] - t[0]) fps) + 1 frames;
            animation time 0 is t[0].
        loop: repeat the animation forever (else play it once).
        follow: the camera follows the CoM horizontally; None: only if the motion spans more
            than ``FOLLOW_EXTENT`` metres.
        force_scale: arrow length per newton [m/N]; default 0.4 m for the robot's weight.
        title: the page title.

    Returns:
        The path written.
    """
    import meshcat
    from meshcat.animation import Animation

    frames = _resample(t, q, lam, phase, fps)
    view = _frame_view(robot, frames.q, follow)
    recorder = _CommandRecorder()
    vis = meshcat.Visualizer(window=recorder)
    scene = _Scene(robot, vis, frames.phase or [], lam is not None, force_scale)
    scene.frame_motion(view)
    anim = Animation(default_framerate=fps)
    for k in range(frames.t.size):
        lam_k = None if frames.lam is None else frames.lam[k]
        states = scene.states(frames.q[k], lam_k, None if frames.phase is None else frames.phase[k])
        if view.follow:
            states.update(scene.view_states(view, view.centers[k]))
        _write_animation(anim, vis, k, states)
    vis.set_animation(anim, play=True, repetitions=math.inf if loop else 1)
    viewer_js = (resources.files("meshcat") / "viewer" / "dist" / "main.min.js").read_text()
    commands = "\n".join(
        f'pinhop_command("{base64.b64encode(packed).decode("ascii")}");'
        for packed in recorder.commands
    )
    html = _HTML.format(title=title, viewer_js=viewer_js, commands=commands)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(html, encoding="utf-8")
    return path


def write_trajectory_html(
    robot: Acrobot, trajectory: Any, path: str | Path, **options: Any
) -> Path:
    """:func:`write_html` of a simulated ``Trajectory`` (its t, q, lam and phase)."""
    return write_html(
        robot, trajectory.t, trajectory.q, path, trajectory.lam, trajectory.phase, **options
    )
