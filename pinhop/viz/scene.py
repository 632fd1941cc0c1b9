"""The meshcat scene of the acrobot: the trajectory checked and resampled into frames, the camera
framing the motion in the x-z plane, the robot, the ground, the contact force arrow and the
phase label (:mod:`pinhop.viz`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from pinhop.errors import ViewerError
from pinhop.robot.model import NQ, Acrobot

__all__ = ["ViewerError"]

FORCE_ARROW_PER_WEIGHT = 0.4
"""Default arrow length for a force equal to the robot's weight [m]."""
TICK_SPACING = 0.5
"""Distance between the ground's tick marks [m]."""
FOLLOW_EXTENT = 3.0
"""Horizontal extent of a motion above which the camera follows the CoM by default [m]."""

_SCENE_NODE = "pinhop"
_ROBOT_NODE = "pinhop/robot"
_GROUND_NODE = "pinhop/ground"
_FORCE_NODE = "pinhop/force"
_LABEL_NODE = "pinhop/phase"
_CAMERA = "/Cameras/default/rotated/<object>"
_CAMERA_FOV = math.radians(75.0)  # meshcat's default vertical field of view
_ASPECT = 4.0 / 3.0  # smallest window aspect ratio the framing allows for
_BACKGROUND = [0.97, 0.97, 0.98]
_GROUND_COLOR = 0x9A9A9A
_TICK_COLOR = 0x404040
_FORCE_COLOR = 0x18A030
_SHAFT_RADIUS = 0.012
_HEAD_LENGTH = 0.06
_ARROW_OFFSET = 0.05  # the arrow is drawn this far in front of the links (towards -y) [m]
_LABEL_SIZE = 1.0


# ---------------------------------------------------------------------------- trajectory input
@dataclass(frozen=True)
class _Frames:
    """A trajectory resampled at the frame rate: what the views draw."""

    t: np.ndarray  # (F,) [s]
    q: np.ndarray  # (F, 4)
    lam: np.ndarray | None  # (F, 2) [N]
    phase: list[str] | None  # F names


def _check_trajectory(
    t: np.ndarray, q: np.ndarray, lam: np.ndarray | None, phase: Sequence[str] | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, list[str] | None]:
    t = np.asarray(t, dtype=float)
    q = np.asarray(q, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ViewerError(f"t.shape={t.shape}, expected (N,) with N >= 1 sample times [s]")
    if q.shape != (t.size, NQ):
        raise ViewerError(f"q.shape={q.shape}, expected ({t.size}, {NQ}) = (x, z, theta1, theta2)")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise ViewerError("t or q has non-finite entries, expected finite values")
    if np.any(np.diff(t) < 0):
        raise ViewerError(f"t is not non-decreasing (first drop at index {np.argmin(np.diff(t))})")
    if lam is not None:
        lam = np.asarray(lam, dtype=float)
        if lam.shape != (t.size, 2) or not np.all(np.isfinite(lam)):
            raise ViewerError(
                f"lam.shape={lam.shape}, expected finite ({t.size}, 2) = (lambda_x, lambda_z) [N]"
            )
    if phase is not None:
        phase = [str(name) for name in phase]
        if len(phase) != t.size:
            raise ViewerError(f"len(phase)={len(phase)}, expected {t.size} phase names")
    return t, q, lam, phase


def _resample(
    t: np.ndarray,
    q: np.ndarray,
    lam: np.ndarray | None,
    phase: Sequence[str] | None,
    fps: float,
) -> _Frames:
    """Frames every 1/fps from t[0] to t[-1]: q and lam interpolated linearly, phase held."""
    t, q, lam, phase = _check_trajectory(t, q, lam, phase)
    if not (math.isfinite(fps) and fps > 0):
        raise ViewerError(f"fps={fps!r}, expected a finite frame rate > 0 [1/s]")
    count = math.floor((t[-1] - t[0]) * fps + 1e-9) + 1
    times = t[0] + np.arange(count) / fps
    q_frames = np.column_stack([np.interp(times, t, q[:, k]) for k in range(NQ)])
    lam_frames = None
    if lam is not None:
        lam_frames = np.column_stack([np.interp(times, t, lam[:, k]) for k in range(2)])
    phase_frames = None
    if phase is not None:
        held = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 1)
        phase_frames = [phase[i] for i in held]
    return _Frames(times, q_frames, lam_frames, phase_frames)


# ---------------------------------------------------------------------------- the scene
@dataclass(frozen=True)
class _NodeState:
    """What one frame sets on a scene node: a pose, a scale, a visibility (None: untouched)."""

    matrix: np.ndarray | None = None
    scale: tuple[float, float, float] | None = None
    visible: bool | None = None


def _translation(x: float, y: float, z: float) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = (x, y, z)
    return matrix


def _arrow_pose(origin: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Pose taking the arrow's local +y axis onto the force direction in the x-z plane."""
    ux, uz = force / np.linalg.norm(force)
    pose = _translation(origin[0], -_ARROW_OFFSET, origin[1])
    pose[:3, :3] = np.array([[uz, ux, 0.0], [0.0, 0.0, -1.0], [-ux, uz, 0.0]])
    return pose


@dataclass(frozen=True)
class _View:
    """Camera framing: the centre of the view per frame [m] and the camera distance [m]."""

    centers: np.ndarray  # (F, 2) = (x, z)
    distance: float
    follow: bool
    x_range: tuple[float, float]  # horizontal extent of the robot over the motion


def _frame_view(robot: Acrobot, q: np.ndarray, follow: bool | None) -> _View:
    """Fit the motion (and the ground) in a side view; follow the CoM if it travels far."""
    points = np.array([robot.points(q_k) for q_k in q])  # (F, 3, 2)
    z_low, z_high = min(0.0, points[..., 1].min()) - 0.5, points[..., 1].max() + 0.6
    x_low, x_high = points[..., 0].min(), points[..., 0].max()
    if follow is None:
        follow = x_high - x_low > FOLLOW_EXTENT
    z_center = 0.5 * (z_low + z_high)
    if follow:
        com_x = np.array([robot.com(q_k)[0] for q_k in q])
        reach = np.abs(points[..., 0] - com_x[:, None]).max() + 0.5
        centers = np.column_stack([com_x, np.full(com_x.size, z_center)])
        width = 2.0 * reach
    else:
        centers = np.tile([0.5 * (x_low + x_high), z_center], (len(q), 1))
        width = x_high - x_low + 1.0
    half_height = max(0.5 * (z_high - z_low), 0.5 * width / _ASPECT)
    distance = half_height / math.tan(0.5 * _CAMERA_FOV)
    return _View(centers, distance, follow, (float(x_low), float(x_high)))


class _Scene:
    """The scene of one robot in a meshcat visualizer, and the node states of each frame."""

    def __init__(
        self,
        robot: Acrobot,
        vis: Any,
        phases: Sequence[str],
        with_force: bool,
        force_scale: float | None,
    ) -> None:
        import meshcat.geometry as mg
        from pinocchio.visualize import MeshcatVisualizer

        self.robot = robot
        self.vis = vis
        self.geometry_data = robot.visual_model.createData()
        pin_viewer = MeshcatVisualizer(robot.model, None, robot.visual_model)
        pin_viewer.initViewer(viewer=vis, open=False)
        pin_viewer.loadViewerModel(rootNodeName=_ROBOT_NODE)
        self.geometry_nodes = [
            pin_viewer.getViewerNodeName(geometry, pin.GeometryType.VISUAL)
            for geometry in robot.visual_model.geometryObjects
        ]
        vis["/Grid"].set_property("visible", False)
        vis["/Axes"].set_property("visible", False)
        vis["/Background"].set_property("top_color", _BACKGROUND)
        vis["/Background"].set_property("bottom_color", _BACKGROUND)
        self.with_force = with_force
        weight = robot.total_mass * float(np.linalg.norm(robot.model.gravity.linear))
        self.force_scale = FORCE_ARROW_PER_WEIGHT / weight if force_scale is None else force_scale
        if not (math.isfinite(self.force_scale) and self.force_scale > 0):
            raise ViewerError(f"force_scale={force_scale!r}, expected a finite length > 0 [m/N]")
        if with_force:
            material = mg.MeshLambertMaterial(color=_FORCE_COLOR)
            vis[f"{_FORCE_NODE}/shaft"].set_object(mg.Cylinder(1.0, _SHAFT_RADIUS), material)
            head = mg.Cylinder(_HEAD_LENGTH, radiusTop=0.0, radiusBottom=2.5 * _SHAFT_RADIUS)
            vis[f"{_FORCE_NODE}/head"].set_object(head, material)
        self.phases = list(dict.fromkeys(str(name) for name in phases))
        for k, name in enumerate(self.phases):  # nodes by index: a name may hold a "/"
            vis[f"{_LABEL_NODE}/{k}"].set_object(_label(mg, name, _LABEL_SIZE))

    def frame_motion(self, view: _View) -> None:
        """Lay the ground under the motion and place the camera for its first frame."""
        self._set_ground(view.x_range)
        self.vis[_CAMERA].set_property("position", [0.0, 0.0, view.distance])
        for node, state in self.view_states(view, view.centers[0]).items():
            self.vis[node].set_transform(state.matrix)

    def _set_ground(self, x_range: tuple[float, float]) -> None:
        import meshcat.geometry as mg

        self.vis[_GROUND_NODE].delete()
        x_low = TICK_SPACING * math.floor(x_range[0] / TICK_SPACING - 6.0)
        x_high = TICK_SPACING * math.ceil(x_range[1] / TICK_SPACING + 6.0)
        depth, thickness = 0.4, 0.3
        ground = self.vis[f"{_GROUND_NODE}/block"]
        ground.set_object(
            mg.Box([x_high - x_low, depth, thickness]), mg.MeshLambertMaterial(color=_GROUND_COLOR)
        )
        ground.set_transform(_translation(0.5 * (x_low + x_high), 0.0, -0.5 * thickness))
        tick = mg.Box([0.02, 0.01, 0.1])
        tick_material = mg.MeshLambertMaterial(color=_TICK_COLOR)
        front = -0.5 * depth - 0.005
        for k, x in enumerate(np.arange(x_low, x_high + 1e-9, TICK_SPACING)):
            node = self.vis[f"{_GROUND_NODE}/tick{k}"]
            node.set_object(tick, tick_material)
            node.set_transform(_translation(x, front, -0.05))
            if abs(x - round(x)) < 1e-9:  # a distance label under every whole metre
                node = self.vis[f"{_GROUND_NODE}/metre{k}"]
                node.set_object(_label(mg, f"{round(x)} m", 0.4))
                node.set_transform(_translation(x, front, -0.19))

    def view_states(self, view: _View, center: np.ndarray) -> dict[str, _NodeState]:
        """Scene offset and phase label for a view centred at (x, z) [m].

        meshcat's orbit controls look at the world origin whatever the camera rig's pose, so
        the view is centred by shifting the whole scene by -center instead of moving the camera.
        """
        states = {_SCENE_NODE: _NodeState(_translation(-center[0], 0.0, -center[1]))}
        if self.phases:
            label_height = center[1] + view.distance * math.tan(0.5 * _CAMERA_FOV) - 0.45
            states[_LABEL_NODE] = _NodeState(_translation(center[0], 0.0, label_height))
        return states

    def states(
        self, q: np.ndarray, lam: np.ndarray | None, phase: str | None
    ) -> dict[str, _NodeState]:
        """Node states drawing the robot at q with the force lam [N] in the named phase."""
        model, data = self.robot.model, self.robot.data
        pin.framesForwardKinematics(model, data, q)
        pin.updateGeometryPlacements(model, data, self.robot.visual_model, self.geometry_data)
        states = {
            node: _NodeState(placement.homogeneous)
            for node, placement in zip(self.geometry_nodes, self.geometry_data.oMg, strict=True)
        }
        if self.with_force:
            states.update(self._force_states(q, lam))
        for k, name in enumerate(self.phases):
            states[f"{_LABEL_NODE}/{k}"] = _NodeState(visible=name == phase)
        return states

    def _force_states(self, q: np.ndarray, lam: np.ndarray | None) -> dict[str, _NodeState]:
        """The arrow of lam from the foot; hidden but still posed (upright) when lam = 0, so
        that every animation track has a key in every frame."""
        magnitude = 0.0 if lam is None else float(np.linalg.norm(lam))
        visible = magnitude >= 1e-9
        direction = np.asarray(lam, dtype=float) if visible else np.array([0.0, 1.0])
        length = max(self.force_scale * magnitude - _HEAD_LENGTH, 1e-3)
        pose = _arrow_pose(self.robot.foot_position(q), direction)
        return {
            _FORCE_NODE: _NodeState(pose, visible=visible),
            f"{_FORCE_NODE}/shaft": _NodeState(
                _translation(0.0, 0.5 * length, 0.0), scale=(1.0, length, 1.0)
            ),
            f"{_FORCE_NODE}/head": _NodeState(_translation(0.0, length + 0.5 * _HEAD_LENGTH, 0.0)),
        }


def _label(mg: Any, text: str, size: float) -> Any:
    """A square text tile of side ``size`` [m] facing the camera (-y), upright, drawn with
    meshcat's ``_text`` canvas texture."""

    class TextTexture(mg.Texture):
        def lower(self, object_data: dict) -> dict:
            return {"uuid": self.uuid, "type": "_text", "text": text, "font_size": 56,
                    "font_face": "sans-serif"}  # fmt: skip

    material = mg.MeshBasicMaterial(map=TextTexture(), transparent=True, side=0)
    tile = mg.Mesh(mg.Box([size, size, 1e-3]), material)
    # Turn the textured +z face to face -y, upright: +90 deg about x. meshcat flattens this
    # matrix row by row and three.js reads it column by column, hence the transpose.
    facing = np.array([[1.0, 0, 0, 0], [0, 0, -1.0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0]])
    tile.geometry.intrinsic_transform = lambda: facing.T
    return tile
