"""The planned cycle (:class:`GaitPlan`): its phases on the collocation interpolant, what it
reports (the paper's purposes), the dense margins it was checked to (:mod:`pinhop.plan.dense`),
and save/load.

Times are relative to the start of each phase. The state between collocation points is the
cubic Hermite interpolant of the knots (through the midpoints by the Hermite-Simpson defects)
and the torque the quadratic through knot, midpoint and knot. The reported quantities are
computed with Pinocchio (:class:`pinhop.robot.model.Acrobot`), not with the optimiser's own model.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from pinhop.contact.laws import touchdown_impact
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import PlanningError
from pinhop.plan.command import GaitCommand, PlanSettings, least_normal_force
from pinhop.plan.margins import PlanCheck
from pinhop.robot.model import Acrobot, load_acrobot

__all__ = ["FORMAT", "GaitPlan"]

FORMAT = 3
"""Version of the saved plan format (part of the cache key; 2: graded meshes; 3: the dense
margins, plans refined until they pass their dense check; format 2 still loads, unchecked)."""


def _rhs(robot: Acrobot, stance: PinnedStance, name: str, x: np.ndarray, u: float) -> np.ndarray:
    """(theta_dot, theta_ddot) of phase ``name`` from Pinocchio."""
    q = np.array([0.0, 0.0, x[0], x[1]])
    v = np.array([0.0, 0.0, x[2], x[3]])
    if name == "F":
        acc = robot.flight_acceleration(q, v, u)[2:]
    else:
        acc = stance.dynamics(q, v, u).a[2:]
    return np.concatenate([x[2:], acc])


@dataclass
class GaitPlan:
    """One planned cycle.

    Attributes:
        robot: the robot the plan was made for: every query answers with its dynamics.
        command: the gait command.
        settings: the planner's settings.
        theta_eq: the rest posture x_eq = (theta_eq, 0) [rad].
        tau_hold: the torque that holds it [N m].
        durations: {"B", "F", "A", "rest"} [s].
        knots: {"B", "F", "A"} -> states (4, 2N + 1) at knots and midpoints.
        torques: {"B", "F", "A"} -> torques (2N + 1,) [N m].
        cost: the objective's value.
        solver: IPOPT's status, iterations and wall time, and how the plan was started.
        margins: the smallest margin per constraint group on its interpolant, as the planner
            checked it (:func:`pinhop.plan.dense.check_plan`; None: not checked).
    """

    robot: Acrobot
    command: GaitCommand
    settings: PlanSettings
    theta_eq: np.ndarray
    tau_hold: float
    durations: dict[str, float]
    knots: dict[str, np.ndarray]
    torques: dict[str, np.ndarray]
    cost: float
    solver: dict[str, Any] = field(default_factory=dict)
    margins: PlanCheck | None = None
    _splines: dict[tuple[str, str], tuple[CubicHermiteSpline, np.ndarray]] = field(
        default_factory=dict, repr=False
    )

    # ------------------------------------------------------------------ interpolation
    def interval_edges(self, name: str) -> np.ndarray:
        """Times of the knots of phase ``name`` [s] (N + 1,; the mesh of its settings)."""
        fractions = self.settings.interval_fractions(name)
        return self.durations[name] * np.concatenate([[0.0], np.cumsum(fractions)])

    def _spline(self, name: str) -> tuple[CubicHermiteSpline, np.ndarray]:
        robot = self.robot
        key = (robot.urdf_sha, name)  # a copy for another robot (dataclasses.replace) recomputes
        if key not in self._splines:
            x = self.knots[name][:, ::2]
            u = self.torques[name][::2]
            times = self.interval_edges(name)
            stance = PinnedStance(robot)
            rates = np.array(
                [_rhs(robot, stance, name, xk, uk) for xk, uk in zip(x.T, u, strict=True)]
            )
            self._splines[key] = (CubicHermiteSpline(times, x.T, rates, axis=0), times)
        return self._splines[key]

    def state(self, name: str, t: float | np.ndarray) -> np.ndarray:
        """(theta, theta_dot) at time(s) t [s] into phase ``name``, shape (4,) or (n, 4)."""
        spline, _ = self._spline(name)
        return spline(np.clip(t, 0.0, self.durations[name]))

    def torque(self, name: str, t: float | np.ndarray) -> np.ndarray | float:
        """The planned torque at time(s) t [s] into phase ``name`` (quadratic per interval)."""
        u = self.torques[name]
        edges = self.interval_edges(name)
        s = np.clip(np.asarray(t, dtype=float), 0.0, self.durations[name])
        k = np.clip(np.searchsorted(edges, s, side="right") - 1, 0, edges.size - 2)
        r = (s - edges[k]) / (edges[k + 1] - edges[k])
        u0, um, u1 = u[2 * k], u[2 * k + 1], u[2 * k + 2]
        value = u0 * (1 - r) * (1 - 2 * r) + 4 * um * r * (1 - r) + u1 * r * (2 * r - 1)
        return float(value) if np.ndim(value) == 0 else value

    # ------------------------------------------------------------------ what the plan reports
    def liftoff_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at the release, foot at the origin and at rest."""
        x = self.knots["B"][:, -1]
        return np.array([0.0, 0.0, x[0], x[1]]), np.array([0.0, 0.0, x[2], x[3]])

    def flight_state(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) of the flight at time(s) t [s] after the release, the CoM on its parabola."""
        robot = self.robot
        q_lo, v_lo = self.liftoff_state()
        c0, vc0 = robot.com(q_lo), robot.com_velocity(q_lo, v_lo)
        ts = np.atleast_1d(np.asarray(t, dtype=float))
        x = np.atleast_2d(self.state("F", ts))
        qs, vs = np.zeros((ts.size, 4)), np.zeros((ts.size, 4))
        for i, (tk, xk) in enumerate(zip(ts, x, strict=True)):
            qk = np.array([0.0, 0.0, xk[0], xk[1]])
            vk = np.array([0.0, 0.0, xk[2], xk[3]])
            offset = robot.com(qk)
            offset_rate = robot.com_velocity(qk, vk)
            com = c0 + vc0 * tk + np.array([0.0, -0.5 * robot.g * tk**2])
            com_rate = vc0 + np.array([0.0, -robot.g * tk])
            qs[i] = [*(com - offset), xk[0], xk[1]]
            vs[i] = [*(com_rate - offset_rate), xk[2], xk[3]]
        if np.ndim(t) == 0:
            return qs[0], vs[0]
        return qs, vs

    def touchdown_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, v-) at the planned touchdown."""
        return self.flight_state(self.durations["F"])

    def report(self) -> dict[str, Any]:
        """The paper's purposes as the plan meets them, from Pinocchio."""
        robot = self.robot
        q_lo, v_lo = self.liftoff_state()
        v_com = robot.com_velocity(q_lo, v_lo)
        q_td, v_td = self.touchdown_state()
        impact = touchdown_impact(robot, q_td, v_td, self.command.mu)
        cycle_time = sum(self.durations.values())
        return {
            "liftoff_direction_deg": math.degrees(math.atan2(v_com[1], v_com[0])),
            "liftoff_momentum": robot.angular_momentum(q_lo, v_lo),
            "liftoff_speed": float(np.hypot(*v_com)),
            "touchdown_posture_deg": np.degrees(q_td[2:]).tolist(),
            "theta_eq_deg": np.degrees(self.theta_eq).tolist(),
            "tau_hold": self.tau_hold,
            "impulse": impact.impulse.tolist(),
            "impulse_ratio": abs(impact.impulse[0]) / impact.impulse[1],
            "advance": float(q_td[0]),
            "cycle_time": cycle_time,
            "speed": float(q_td[0]) / cycle_time,
            "flight_time": self.durations["F"],
            "durations": dict(self.durations),
            "peak_torque": max(float(np.abs(u).max()) for u in self.torques.values()),
            "lambda_min": self.lambda_min(),
            "cost": self.cost,
        }

    def lambda_min(self) -> float:
        """The least normal force of the plan's stance [N] (:func:`least_normal_force`)."""
        return least_normal_force(self.command, self.robot)

    # ------------------------------------------------------------------ save and load
    def to_json(self) -> dict[str, Any]:
        """The plan as plain data (what :meth:`save` writes)."""
        return {
            "format": FORMAT,
            "command": self.command.key(),
            "settings": self.settings.key(),
            "theta_eq": self.theta_eq.tolist(),
            "tau_hold": self.tau_hold,
            "durations": self.durations,
            "knots": {k: v.tolist() for k, v in self.knots.items()},
            "torques": {k: v.tolist() for k, v in self.torques.items()},
            "cost": self.cost,
            "solver": self.solver,
            "robot": asdict(self.robot.params),
            "urdf_sha": self.robot.urdf_sha,
            "margins": None if self.margins is None else self.margins.to_json(),
        }

    @classmethod
    def from_json(cls, data: dict[str, Any], robot: Acrobot) -> GaitPlan:
        """A plan from :meth:`to_json`'s data, for ``robot``.

        Raises:
            PlanningError: the data is of another format, or the plan was made for another
                robot (another URDF).
        """
        if data.get("format") not in (2, FORMAT):
            raise PlanningError(f"plan format {data.get('format')!r}, expected 2 or {FORMAT}")
        made_for = data.get("urdf_sha")
        if made_for != robot.urdf_sha:
            raise PlanningError(
                f"the plan was made for the robot with URDF hash {made_for!r} "
                f"({data.get('robot', 'parameters not saved')}), expected this robot's "
                f"{robot.urdf_sha!r} ({asdict(robot.params)}): plan it for this robot"
            )
        command = dict(data["command"])
        if command.get("theta_td") is not None:
            command["theta_td"] = tuple(command["theta_td"])
        settings = dict(data["settings"])
        settings["durations"] = {k: tuple(v) for k, v in settings["durations"].items()}
        return cls(
            robot=robot,
            command=GaitCommand(**command),
            settings=PlanSettings(**settings),
            theta_eq=np.array(data["theta_eq"]),
            tau_hold=float(data["tau_hold"]),
            durations={k: float(v) for k, v in data["durations"].items()},
            knots={k: np.array(v) for k, v in data["knots"].items()},
            torques={k: np.array(v) for k, v in data["torques"].items()},
            cost=float(data["cost"]),
            solver=dict(data.get("solver", {})),
            margins=None if data.get("margins") is None else PlanCheck.from_json(data["margins"]),
        )

    def save(self, path: str | Path) -> Path:
        """Write the plan as JSON, atomically (a temporary file renamed into place)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, suffix=".tmp", delete=False) as f:
            json.dump(self.to_json(), f)
        os.replace(f.name, path)
        return path

    @classmethod
    def load(cls, path: str | Path, robot: Acrobot | None = None) -> GaitPlan:
        """Read a plan written by :meth:`save`, for ``robot`` (default the shipped URDF's
        robot); a plan made for another robot raises :class:`PlanningError`."""
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise PlanningError(f"cannot read a gait plan from {str(path)!r}: {exc}") from None
        return cls.from_json(data, load_acrobot() if robot is None else robot)
