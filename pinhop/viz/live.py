"""The live meshcat viewer: a trajectory played in the browser, its zmq server stopped on Ctrl-C, a
kill or a closed terminal (:mod:`pinhop.viz`).
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from pinhop.robot.model import Acrobot
from pinhop.viz.scene import ViewerError, _frame_view, _NodeState, _resample, _Scene

__all__ = ["LiveViewer", "play_live"]


# ---------------------------------------------------------------------------- live viewer
class LiveViewer:
    """A meshcat server showing the robot, its contact force and phase, at real time.

    Starting it spawns meshcat's server process and prints the URL to open in a browser.
    Close it (or use it in a ``with`` block) to kill that process: it would otherwise outlive
    a crashed parent.

    Args:
        robot: the acrobot to show.
        phases: the phase names a label is prepared for.
        force_scale: arrow length per newton [m/N]; default 0.4 m for the robot's weight.
    """

    def __init__(
        self,
        robot: Acrobot,
        phases: Sequence[str] = ("stance", "flight"),
        force_scale: float | None = None,
    ) -> None:
        import meshcat

        self.robot = robot
        self._handlers = _exit_on_termination()  # before the server exists: no gap
        try:
            self._vis = meshcat.Visualizer()
        except BaseException:
            _restore(self._handlers)
            raise
        self.url: str = self._vis.url()
        try:
            self._scene = _Scene(robot, self._vis, phases, True, force_scale)
            # Until a trajectory is played: the robot's reach around a foot at the origin.
            reach = np.array([[0.0, 0.0, angle, 0.0] for angle in (0.0, math.pi / 2, math.pi)])
            self._scene.frame_motion(_frame_view(robot, reach, follow=False))
        except BaseException:
            self.close()
            raise

    @property
    def server_process(self) -> Any:
        """The meshcat server's ``subprocess.Popen`` (None once closed)."""
        return self._vis.window.server_proc if self._vis is not None else None

    def show(self, q: np.ndarray, lam: np.ndarray | None = None, phase: str | None = None) -> None:
        """Display one frame: the robot at q, the force lam (2,) [N] and the phase label."""
        self._open_vis()
        q = self.robot.check_q(q)
        if lam is not None:
            lam = np.asarray(lam, dtype=float)
            if lam.shape != (2,) or not np.all(np.isfinite(lam)):
                raise ViewerError(f"lam={lam!r}, expected a finite (lambda_x, lambda_z) [N]")
        if phase is not None and phase not in self._scene.phases:
            raise ViewerError(f"phase={phase!r}, expected one of {self._scene.phases}")
        for node, state in self._scene.states(q, lam, phase).items():
            self._set(node, state)

    def _set(self, node: str, state: _NodeState) -> None:
        target = self._vis[node]
        if state.matrix is not None:
            scale = np.ones(3) if state.scale is None else np.asarray(state.scale)
            target.set_transform(state.matrix @ np.diag([*scale, 1.0]))
        if state.visible is not None:
            target.set_property("visible", state.visible)

    def play(
        self,
        t: np.ndarray,
        q: np.ndarray,
        lam: np.ndarray | None = None,
        phase: Sequence[str] | None = None,
        *,
        speed: float = 1.0,
        fps: float = 30.0,
        follow: bool | None = None,
    ) -> None:
        """Play a trajectory (arrays as in :func:`write_html`) at ``speed`` times real time."""
        if not (math.isfinite(speed) and speed > 0):
            raise ViewerError(f"speed={speed!r}, expected a finite playback speed > 0")
        frames = _resample(t, q, lam, phase, fps)
        view = _frame_view(self.robot, frames.q, follow)
        self._scene.frame_motion(view)
        start = time.perf_counter()
        for k in range(frames.t.size):
            delay = start + (frames.t[k] - frames.t[0]) / speed - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            self.show(
                frames.q[k],
                None if frames.lam is None else frames.lam[k],
                None if frames.phase is None else frames.phase[k],
            )
            if view.follow:
                for node, state in self._scene.view_states(view, view.centers[k]).items():
                    self._set(node, state)

    def wait_for_browser(self) -> None:
        """Block until a browser has opened :attr:`url`."""
        print(f"waiting for a browser at {self.url} ...")
        self._open_vis().wait()

    def static_html(self) -> str:
        """The scene the server holds now as one self-contained HTML page (meshcat's
        ``static_html``: what a browser opening :attr:`url` receives), e.g. to save a frame."""
        return str(self._open_vis().static_html())

    def _open_vis(self) -> Any:
        if self._vis is None:
            raise ViewerError("the live viewer is closed, expected an open one")
        return self._vis

    def close(self) -> None:
        """Kill the meshcat server process and close the connection (idempotent)."""
        if self._vis is None:
            return
        window = self._vis.window
        window.server_proc.kill()
        window.server_proc.wait()
        window.zmq_socket.close(linger=0)
        self._vis = None
        _restore(self._handlers)

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


_TERMINATING = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name)
)


def _raise_exit(signum: int, frame: object) -> None:
    raise SystemExit(128 + signum)


def _exit_on_termination() -> dict[int, Any]:
    """Make SIGTERM and SIGHUP raise SystemExit (module docstring); returns the previous
    handlers. Only the main thread can set handlers: elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {number: signal.signal(number, _raise_exit) for number in _TERMINATING}


def _restore(handlers: dict[int, Any]) -> None:
    for number, handler in handlers.items():  # None: a handler set outside Python
        signal.signal(number, signal.SIG_DFL if handler is None else handler)


def play_live(
    robot: Acrobot,
    trajectory: Any,
    *,
    speed: float = 1.0,
    fps: float = 30.0,
    repeat: int | None = 1,
    wait_for_browser: bool = False,
) -> None:
    """Start a live meshcat viewer, print its URL, play a ``Trajectory``, then close it.

    Args:
        robot: the acrobot.
        trajectory: a simulated ``Trajectory`` (t, q, lam, phase).
        speed: playback speed, 1 = real time.
        fps: frames per second sent to the viewer [1/s].
        repeat: how many times to play it; None: until interrupted (Ctrl-C).
        wait_for_browser: wait until a browser has opened the URL before playing.
    """
    if repeat is not None and repeat < 1:
        raise ViewerError(f"repeat={repeat!r}, expected a count >= 1 or None (forever)")
    phases = list(dict.fromkeys(str(name) for name in trajectory.phase))
    with LiveViewer(robot, phases) as viewer:
        if wait_for_browser:
            viewer.wait_for_browser()
        played = 0
        try:
            while repeat is None or played < repeat:
                viewer.play(
                    trajectory.t, trajectory.q, trajectory.lam, trajectory.phase,
                    speed=speed, fps=fps,
                )  # fmt: skip
                played += 1
        except KeyboardInterrupt:
            print("live viewer interrupted")
