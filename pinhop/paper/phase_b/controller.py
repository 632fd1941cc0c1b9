"""Phase B's controller: the planned path from x_eq to the take-off state x_pl tracked in closed
loop through the stance QP (section 5.2.1; :mod:`pinhop.paper.phase_b.plan`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from pinhop.contact.laws import stance_dynamics
from pinhop.control.qp.solver import StanceQP
from pinhop.control.qp.terms import SolverError, stance_affine
from pinhop.errors import ControllerError, InfeasibleError
from pinhop.paper.outputs import (
    affine_dynamics,
    lie_derivatives,
    stabilised_torque,
)
from pinhop.paper.phase_b.plan import PhaseBPlan
from pinhop.robot.model import Acrobot
from pinhop.sim.hybrid import Controller
from pinhop.sim.trajectory import Event

__all__ = ["PhaseBController"]


class PhaseBController:
    """Tracks a phase-B plan forward from x_eq to x_pl (stance), then hands over.

    The torque makes hddot = -k1 h - k2 hdot + L_g L_f h u for h_tdb in plan time
    t_p = t - t_start - T_b, with the transversal correction u = -K(t_p) (x - x*(t_p)) on
    x = (theta1, theta2, theta1dot, theta2dot): K is the finite-horizon LQR gain of the
    linearisation of that closed loop along the plan (Riccati equation integrated backward from
    K(0) with weight ``final_weights``). With ``use_qp`` the torque comes from
    :class:`pinhop.control.qp.StanceQP` with this desired output acceleration, which keeps lam_z >=
    lam_min, the friction cone and the torque limit; without it, from
    :func:`pinhop.paper.outputs.stabilised_torque` plus u.

    Measured on the stand-in plan of ``tests/paper/phase_b/test_phase_b.py`` (T_b = 0.72 s, mu = 1):
    from x_eq the x_pl error is 1e-11 rad; from x_eq off by 0.05 deg and 1e-3 rad/s it is 2.4e-4 rad
    (2.9e-3 rad with the output feedback alone); from 12 seeded starts off by up to 0.1 deg and
    2e-3 rad/s, at most 0.018 deg; off by up to 0.5 deg and 1e-2 rad/s, 0.03 to 0.55 deg, with
    the QP's cone bound active for much of the motion (without the QP, four of six slipped).

    Args:
        robot: the acrobot.
        plan: the phase-B plan.
        k1: output stiffness [1/s^2].
        k2: output damping [1/s].
        state_weights: LQR weights on the state error along the plan (4,).
        final_weights: LQR weights on the state error at x_pl (4,).
        torque_weight: LQR weight on the correction torque [1/(N m)^2].
        grid_step: spacing of the linearisation grid [s].
        use_qp: filter the torque through the stance QP.
        bound_margin: the QP keeps lam_z >= (1 + bound_margin) lam_min and |lam_x| <=
            (1 - bound_margin) mu lam_z, so that an active bound is strictly inside the
            simulator's slip surface and the plan's lam_min [-].
        t_start: simulation time at which phase B starts (x_eq) [s].
        then: controller for t > t_start + T_b and for flight (e.g. the lift-off controller).
    """

    def __init__(
        self,
        robot: Acrobot,
        plan: PhaseBPlan,
        k1: float = 100.0,
        k2: float = 20.0,
        state_weights: tuple[float, float, float, float] = (1.0, 1.0, 0.1, 0.1),
        final_weights: tuple[float, float, float, float] = (1e5, 1e5, 1e3, 1e3),
        torque_weight: float = 1.0,
        grid_step: float = 0.01,
        use_qp: bool = True,
        bound_margin: float = 0.05,
        t_start: float = 0.0,
        then: Controller | None = None,
    ) -> None:
        if not (k1 > 0 and k2 > 0):
            raise ControllerError(f"{k1=}, {k2=}, expected positive output gains")
        if not torque_weight > 0:
            raise ControllerError(f"{torque_weight=}, expected a positive weight")
        self.robot = robot
        self.plan = plan
        self.k1 = float(k1)
        self.k2 = float(k2)
        self.t_start = float(t_start)
        self.then = then
        self.output = plan.output()
        self.qp = (
            StanceQP(
                robot,
                lambda_min=(1.0 + bound_margin) * plan.lambda_min,
                mu=(1.0 - bound_margin) * plan.mu,
                max_iter=2000,
            )
            if use_qp
            else None
        )
        self.active_log: list[tuple[float, tuple[str, ...]]] = []
        self.qp_iterations: list[int] = []
        self.solver_fallbacks = 0
        self.infeasible_states = 0
        n = max(2, math.ceil(plan.t_b / grid_step) + 1)
        self.grid = np.linspace(-plan.t_b, 0.0, n)
        self.gains = self._lqr_gains(
            np.diag(state_weights), np.diag(final_weights), float(torque_weight)
        )

    @property
    def t_end(self) -> float:
        """Simulation time at which x_pl is reached [s]."""
        return self.t_start + self.plan.t_b

    def _closed_loop(self, t: float, x: np.ndarray) -> np.ndarray:
        """xdot of the stance dynamics under the stabilised output-zeroing torque."""
        q = np.array([0.0, 0.0, x[0], x[1]])
        v = np.array([0.0, 0.0, x[2], x[3]])
        tau = stabilised_torque(self.robot, self.output, q, v, t, "stance", self.k1, self.k2)
        return np.concatenate([x[2:], stance_dynamics(self.robot, q, v, tau).a[2:]])

    def _linearisation(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the closed loop at the planned state (central differences in x)."""
        q, v = self.plan.state(t)
        x = np.concatenate([q[2:], v[2:]])
        step = 1e-6
        columns = []
        for k in range(4):
            dx = np.zeros(4)
            dx[k] = step
            columns.append(
                (self._closed_loop(t, x + dx) - self._closed_loop(t, x - dx)) / (2 * step)
            )
        b = affine_dynamics(self.robot, q, v, "stance")[1]
        return np.column_stack(columns), np.concatenate([[0.0, 0.0], b[2:]])

    def _lqr_gains(self, weights: np.ndarray, final: np.ndarray, torque_weight: float):
        """K(t) on the grid from the Riccati equation integrated backward from t = 0."""
        pairs = [self._linearisation(t) for t in self.grid]
        a_grid = np.array([p[0] for p in pairs])
        b_grid = np.array([p[1] for p in pairs])

        def interpolate(grid_values: np.ndarray, t: float) -> np.ndarray:
            k = int(np.clip(np.searchsorted(self.grid, t) - 1, 0, self.grid.size - 2))
            w = (t - self.grid[k]) / (self.grid[k + 1] - self.grid[k])
            return (1.0 - w) * grid_values[k] + w * grid_values[k + 1]

        def riccati(t: float, p_flat: np.ndarray) -> np.ndarray:
            p = p_flat.reshape(4, 4)
            a = interpolate(a_grid, t)
            pb = p @ interpolate(b_grid, t)
            return -(a.T @ p + p @ a - np.outer(pb, pb) / torque_weight + weights).ravel()

        sol = solve_ivp(
            riccati,
            (0.0, self.grid[0]),
            final.ravel(),
            t_eval=self.grid[::-1],
            rtol=1e-8,
            atol=1e-8,
        )
        if sol.status != 0:
            raise ControllerError(f"Riccati integration of phase B failed: {sol.message}")
        p_grid = sol.y.T[::-1].reshape(-1, 4, 4)
        return np.einsum("nij,nj->ni", p_grid, b_grid) / torque_weight

    def gain(self, t_plan: float) -> np.ndarray:
        """K(t_p) (4,) [N m per rad, rad/s], linearly interpolated on the grid."""
        return np.array([np.interp(t_plan, self.grid, self.gains[:, k]) for k in range(4)])

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        """Elbow torque [N m] (the simulator's controller interface)."""
        if phase != "stance" or t > self.t_end + 1e-9:
            if self.then is None:
                raise ControllerError(
                    f"phase B asked for a torque at t={t:.6f} s in {phase!r}: it controls the "
                    f"stance on [{self.t_start}, {self.t_end}] s only; pass then=<controller>"
                )
            return self.then.torque(t, q, v, phase)
        t_plan = float(np.clip(t - self.t_end, -self.plan.t_b, 0.0))
        q_ref, v_ref = self.plan.state(t_plan)
        error = np.concatenate([q[2:] - q_ref[2:], v[2:] - v_ref[2:]])
        correction = -float(self.gain(t_plan) @ error)
        if self.qp is None:
            return correction + stabilised_torque(
                self.robot, self.output, q, v, t_plan, "stance", self.k1, self.k2
            )
        lie = lie_derivatives(self.robot, self.output, q, v, t_plan, "stance")
        desired = -self.k1 * lie.h - self.k2 * lie.Lf_h + lie.LgLf_h * correction
        try:
            solution = self.qp.solve(
                q, v, self.output.jacobian(q, t_plan), self.output.drift(q, v, t_plan), desired
            )
        except SolverError:
            # proxsuite stalls on extreme requests (|desired| ~ 1e4, e.g. the integrator's
            # first trial step); the QP's optimum is then the clip of the unconstrained torque
            # to the closed-form feasible interval (pinhop.control.qp's own oracle).
            self.solver_fallbacks += 1
            interval = self.qp.torque_interval(stance_affine(self.robot, q, v))
            return float(np.clip((desired - lie.Lf2_h) / lie.LgLf_h, interval.low, interval.high))
        except InfeasibleError:
            # no torque keeps the contact here: leave it to the simulator's physics (slip or
            # lift-off) with the unconstrained torque at the torque limit
            self.infeasible_states += 1
            limit = self.qp.torque_limit
            return float(np.clip((desired - lie.Lf2_h) / lie.LgLf_h, -limit, limit))
        self.qp_iterations.append(solution.iterations)
        if solution.active:
            self.active_log.append((t, solution.active))
        return solution.tau

    def on_event(self, event: Event) -> None:
        """Pass hybrid events on to the next controller."""
        handler = getattr(self.then, "on_event", None)
        if callable(handler):
            handler(event)
