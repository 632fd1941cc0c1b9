"""Contact-aware task-space inverse dynamics: a proxsuite QP over (vdot, tau, lam) in stance.

The decision variable is z = (vdot, tau, lam) in R^7: the generalized acceleration (4,), the
elbow torque and the contact force of the ground on the robot (lam_x, lam_z) (sign convention of
:mod:`pinhop.contact`). The problem solved at each state (q, v) is

    minimise    1/2 sum_k w_k (j_k vdot + jdot_k v - xi_ddot_d,k)^2 + 1/2 eps |z|^2
    subject to  M vdot + h = S tau + J^T lam          (stance dynamics, eq. (6))
                J vdot + Jdot v = 0                   (the foot stays on the ground)
                lam_z >= lam_min                      (unilateral contact with a margin)
                |lam_x| <= mu lam_z                   (friction cone)
                |tau| <= tau_max                      (torque limit)

where j_k is the row of an output's Jacobian, jdot_k v its drift and xi_ddot_d,k the desired
output acceleration (eqs. (9)-(11): with the constraints inactive the optimum is output zeroing
c = -L_f^2 h / L_g L_f h of eq. (11), up to the regularisation eps).

With one actuator and two contact rows, the equalities leave a single free input: vdot and lam
are affine in tau (vdot = a0 + a1 tau, lam = l0 + l1 tau), so every inequality is an interval
of tau. The workspace computes that interval in closed form and raises
:class:`pinhop.errors.InfeasibleError` when it is empty, before the solver is asked: proxsuite
does not reliably flag an empty feasible set (it runs to ``max_iter``). The closed form is also
the reference the tests compare the solver with (the optimum is a clip of the unconstrained
one to the interval).

Two entries: :meth:`StanceQP.solve` (any output rows; proxsuite at every call, warm started
from the closed form) and :meth:`StanceQP.nearest_torque` (the controllers' tick: the torque
nearest to a desired one that keeps the contact, from one stance-terms evaluation). Where no
bound binds at the optimum, the optimum is the stationary point of the reduced quadratic in
tau, which the second entry returns in closed form (proxsuite, warm started there, would
return it with 0 iterations); where a bound binds, proxsuite solves the active-set problem.
Where the robot's compiled kernel loads, that closed form (the stance terms, the interval,
the stationary point) is one call into it (:mod:`pinhop.compiled`'s ``stance_nearest``, the
Python route's arithmetic in the same order: tests/control/test_qp.py holds the two to the bit).
"""

from __future__ import annotations

import ctypes
import math
import struct
from collections.abc import Callable, Sequence

import numpy as np
import proxsuite

from pinhop.contact.pinned import PinnedStance
from pinhop.control.qp.proxqp import (
    kkt_guess,
    reduced,
    regularization,
    set_problem,
    solve_proxsuite,
)
from pinhop.control.qp.terms import (
    _LAM_X,
    _LAM_Z,
    _NZ,
    _TAU,
    QPProblem,
    QPSolution,
    StanceAffine,
    TorqueInterval,
    _intersect,
    _state,
    stance_affine,
)
from pinhop.errors import InfeasibleError, PinhopError, SolverError
from pinhop.robot.model import NQ, Acrobot

__all__ = ["BOUND_NAMES", "DEFAULT_LAMBDA_MIN_FRACTION", "StanceQP"]

DEFAULT_LAMBDA_MIN_FRACTION = 0.02
"""Default lam_min as a fraction of the robot's weight m g."""

BOUND_NAMES = ("lambda_min", "friction_forward", "friction_backward", "torque_limit")
"""Names of the inequality rows: lam_z >= lam_min, lam_x <= mu lam_z, -lam_x <= mu lam_z and
|tau| <= tau_max (the torque row is active at either end)."""

_THETA2_ROWS = np.array([[0.0, 0.0, 0.0, 1.0]])  # the elbow's acceleration as the output
# the kernel's stance_nearest io: 6 settings, the state and the desired torque (5, packed at
# byte _NEAREST_AT), the affine map (8), low, high and the stationary torque (_NEAREST_FREE)
_NEAREST_IN, _NEAREST_AT, _NEAREST_FREE = struct.Struct("5d"), 6 * 8, 21


class StanceQP:
    """A proxsuite dense workspace, set up once and warm started, for the stance QP above.

    Each solve warm starts proxsuite (``InitialGuess.WARM_START``) from the closed-form optimum
    and its multipliers: the torque is the clip of the reduced problem's minimiser to the
    feasible interval, the multiplier of the binding bound follows from the reduced stationarity
    and the equality multipliers from the full one (:meth:`_kkt_guess`). proxsuite checks that
    point against its tolerances and iterates only where it falls short (0 iterations on the
    seeded test states); a wrong guess costs iterations, never a wrong answer.
    ``WARM_START_WITH_PREVIOUS_RESULT`` would also reuse the previous proximal parameters; on
    random states it stalled at mu_eq = 1e-9 until ``max_iter`` in 5 of 200 solves.

    Args:
        robot: the acrobot.
        n_outputs: number of output rows the objective tracks.
        lambda_min: lower bound on lam_z [N]; default ``DEFAULT_LAMBDA_MIN_FRACTION`` m g.
        mu: friction coefficient (``math.inf`` drops the cone rows).
        torque_limit: |tau| bound [N m]; default the URDF's effort limit.
        weights: weight of each output row (n_outputs,); default all ones.
        regularization: eps of the objective, keeps the Hessian positive definite.
        eps_abs: proxsuite absolute tolerance (<= 1e-10 by default).
        max_iter: proxsuite iteration cap.
        active_tol: an inequality with slack below this [N, N m] is reported active.
        compiled: :meth:`nearest_torque`'s closed form and the stance terms in the robot's
            compiled kernel where it loads (:mod:`pinhop.compiled`; the same arithmetic in the
            same order as the Python route, which False selects).

    The settings are read at construction (the compiled closed form holds a copy).
    """

    def __init__(
        self,
        robot: Acrobot,
        n_outputs: int = 1,
        lambda_min: float | None = None,
        mu: float = 1.0,
        torque_limit: float | None = None,
        weights: Sequence[float] | None = None,
        regularization: float = 1e-9,
        eps_abs: float = 1e-11,
        max_iter: int = 200,
        active_tol: float = 1e-7,
        compiled: bool = True,
    ) -> None:
        if not (isinstance(n_outputs, int) and n_outputs >= 1):
            raise PinhopError(f"{n_outputs=}, expected an integer >= 1")
        weight_mg = robot.weight
        if lambda_min is None:
            lambda_min = DEFAULT_LAMBDA_MIN_FRACTION * weight_mg
        if torque_limit is None:
            torque_limit = robot.torque_limit
        checks = {
            "lambda_min": (lambda_min, math.isfinite(lambda_min) and lambda_min >= 0, ">= 0"),
            "mu": (mu, mu > 0, "> 0 (math.inf for no slip)"),
            "torque_limit": (torque_limit, math.isfinite(torque_limit) and torque_limit > 0, "> 0"),
            "regularization": (regularization, 0 < regularization < 1e-3, "in (0, 1e-3)"),
            "eps_abs": (eps_abs, 0 < eps_abs <= 1e-10, "in (0, 1e-10]"),
        }
        for name, (value, ok, expected) in checks.items():
            if not ok:
                raise PinhopError(f"{name}={value!r}, expected a value {expected}")
        w = np.ones(n_outputs) if weights is None else np.asarray(weights, dtype=float)
        if w.shape != (n_outputs,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
            raise PinhopError(f"weights={w}, expected {n_outputs} finite positive values")
        self.robot = robot
        self.n_outputs = n_outputs
        self.lambda_min = float(lambda_min)
        self.mu = float(mu)
        self.torque_limit = float(torque_limit)
        self.weights = w
        self.regularization = float(regularization)
        self.active_tol = float(active_tol)
        self._friction = math.isfinite(self.mu)
        self._scale = max(1.0, self.torque_limit)  # of the bounds' tolerances, at least
        self._c, self._l, self._u = self._inequalities()
        self._qp = proxsuite.proxqp.dense.QP(_NZ, NQ + 2, self._c.shape[0])
        self._qp.settings.eps_abs = eps_abs
        self._qp.settings.eps_rel = 0.0
        self._qp.settings.max_iter = max_iter
        # infeasibility is decided in closed form; proxsuite's own test misfires on warm starts
        self._qp.settings.eps_primal_inf = 1e-14
        self._qp.settings.eps_dual_inf = 1e-14
        self._qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
        self._initialised = False
        self._stance = PinnedStance(robot, compiled)
        self._kernel_nearest: Callable[[int], int] | None = None
        if self._stance.compiled and n_outputs == 1:
            from pinhop.compiled.check import load_kernel  # loaded (and cached) by PinnedStance

            kernel = load_kernel(robot)
            assert kernel is not None
            settings = (self.lambda_min, self.mu, self.torque_limit, self._scale)
            self._io = (ctypes.c_double * 22)(*settings, self.regularization, w[0])
            self._io_address = ctypes.addressof(self._io)
            self._kernel_nearest = kernel.stance_nearest
        # the problem data, updated in place: with the foot Jacobian J = [I2 0] (checked by
        # PinnedStance) only M in A, h in b, g and (when the output rows change) H vary
        self._rows_key: bytes | None = None
        self._weight_list = self.weights.tolist()
        self._bound_names = BOUND_NAMES if self._friction else (BOUND_NAMES[0], BOUND_NAMES[3])
        self._hessian = self.regularization * np.eye(_NZ)
        self._gradient = np.zeros(_NZ)
        self._eq = np.zeros((NQ + 2, _NZ))
        self._eq[:NQ, _TAU] = -robot.actuation()
        self._eq[:NQ, _LAM_X:] = -np.eye(2, NQ).T
        self._eq[NQ:, :NQ] = np.eye(2, NQ)
        self._rhs = np.zeros(NQ + 2)

    def _inequalities(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows of l <= C z <= u in the order of :data:`BOUND_NAMES` (cone rows if mu < inf)."""
        rows = [np.eye(_NZ)[_LAM_Z]]
        low = [self.lambda_min]
        up = [math.inf]
        if self._friction:
            forward = np.zeros(_NZ)
            forward[[_LAM_X, _LAM_Z]] = (1.0, -self.mu)
            backward = np.zeros(_NZ)
            backward[[_LAM_X, _LAM_Z]] = (-1.0, -self.mu)
            rows += [forward, backward]
            low += [-math.inf, -math.inf]
            up += [0.0, 0.0]
        rows.append(np.eye(_NZ)[_TAU])
        low.append(-self.torque_limit)
        up.append(self.torque_limit)
        return np.array(rows), np.array(low), np.array(up)

    @property
    def solver(self) -> proxsuite.proxqp.dense.QP:
        """The proxsuite workspace (for diagnostics: settings, ``results.info``)."""
        return self._qp

    @property
    def problem(self) -> QPProblem:
        """Copies of the QP's data as proxsuite last solved it (H, g, A, b, C, l, u)."""
        data = (self._hessian, self._gradient, self._eq, self._rhs, self._c, self._l, self._u)
        return QPProblem(*(a.copy() for a in data))

    @property
    def stance(self) -> PinnedStance:
        """The stance terms' route this workspace evaluates (compiled or crba/nle)."""
        return self._stance

    @property
    def compiled_nearest(self) -> bool:
        """Whether :meth:`nearest_torque`'s closed form runs in the robot's compiled kernel."""
        return self._kernel_nearest is not None

    def torque_interval(self, affine: StanceAffine) -> TorqueInterval:
        """The closed-form set of torques meeting every inequality (may be empty)."""
        lam0, lam1 = affine.l0, affine.l1
        return self._interval(float(lam0[0]), float(lam0[1]), float(lam1[0]), float(lam1[1]))

    def _interval(self, l0_x: float, l0_z: float, l1_x: float, l1_z: float) -> TorqueInterval:
        """:meth:`torque_interval` from lam = (l0_x, l0_z) + (l1_x, l1_z) tau, on floats."""
        low, high, lines = self._limits(l0_x, l0_z, l1_x, l1_z)
        per_bound = dict(zip(self._bound_names, lines, strict=True))
        return TorqueInterval(low=low, high=high, per_bound=per_bound)

    def _limits(
        self, l0_x: float, l0_z: float, l1_x: float, l1_z: float
    ) -> tuple[float, float, list[tuple[float, float]]]:
        """(low, high) of the feasible torques [N m] and each bound's interval, in the order
        of the workspace's bound names."""
        lines, scale = self._lines(l0_x, l0_z, l1_x, l1_z)
        inf, limit = math.inf, self.torque_limit
        each = [_intersect((line,), -inf, inf, scale) for line in lines]
        return (*_intersect(lines, -limit, limit, scale), [*each, (-limit, limit)])

    def _bounds(self, l0_x: float, l0_z: float, l1_x: float, l1_z: float) -> tuple[float, float]:
        """(low, high) of :meth:`_limits` alone (the controllers' tick)."""
        lines, scale = self._lines(l0_x, l0_z, l1_x, l1_z)
        return _intersect(lines, -self.torque_limit, self.torque_limit, scale)

    def _lines(
        self, l0_x: float, l0_z: float, l1_x: float, l1_z: float
    ) -> tuple[tuple[tuple[float, float], ...], float]:
        """The contact bounds as lines c0 + c1 tau >= 0 [N] in the order of the bound names
        (lam_z >= lam_min, then with a finite mu the cone's two sides), and the scale of
        their tolerances [N, N m]."""
        scale, size_x, size_z = self._scale, abs(l0_x), abs(l0_z)
        if size_x > scale:
            scale = size_x
        if size_z > scale:
            scale = size_z
        normal = (l0_z - self.lambda_min, l1_z)
        if not self._friction:
            return (normal,), scale
        mu = self.mu
        forward = (mu * l0_z - l0_x, mu * l1_z - l1_x)
        return (normal, forward, (mu * l0_z + l0_x, mu * l1_z + l1_x)), scale

    def solve(
        self,
        q: np.ndarray,
        v: np.ndarray,
        jacobian: np.ndarray,
        drift: np.ndarray | float,
        desired: np.ndarray | float,
    ) -> QPSolution:
        """Torque, acceleration and contact force tracking the desired output accelerations.

        Args:
            q: configuration (4,), foot on the ground.
            v: velocity (4,), foot at rest.
            jacobian: output Jacobian rows j_k, shape (n_outputs, 4) (or (4,) for one output).
            drift: jdot_k v for each row, shape (n_outputs,) [1/s^2 in the output's unit].
            desired: desired output accelerations xi_ddot_d, shape (n_outputs,).

        Raises:
            InfeasibleError: no torque meets lam_z >= lam_min, the cone and the torque limit.
            SolverError: proxsuite failed on a feasible problem.
        """
        state = _state(self.robot, q, v)
        q, v = (np.array(x, dtype=float) for x in state)
        k = self.n_outputs
        if (
            k == 1
            and type(jacobian) is np.ndarray
            and jacobian.shape == (NQ,)
            and jacobian.dtype == np.float64
            and isinstance(drift, (float, int))
            and isinstance(desired, (float, int))
        ):  # the common single-output call, without the generic conversions
            rows = jacobian.reshape(1, NQ)
            drift = np.array([drift], dtype=float)
            desired = np.array([desired], dtype=float)
        else:
            rows = np.atleast_2d(np.asarray(jacobian, dtype=float))
            drift = np.atleast_1d(np.asarray(drift, dtype=float))
            desired = np.atleast_1d(np.asarray(desired, dtype=float))
        if rows.shape != (k, NQ) or drift.shape != (k,) or desired.shape != (k,):
            raise PinhopError(
                f"jacobian.shape={rows.shape}, drift.shape={drift.shape}, "
                f"desired.shape={desired.shape}, expected ({k}, {NQ}), ({k},), ({k},)"
            )
        task = rows.ravel().tolist() + drift.tolist() + desired.tolist()
        if not math.isfinite(sum(task)):
            for name, arr in (("jacobian", rows), ("drift", drift), ("desired", desired)):
                if not np.all(np.isfinite(arr)):
                    raise PinhopError(f"{name}={arr} is not finite, expected finite values")
        affine = self._stance.affine_of(*state)
        interval = self._feasible(q, v, affine)
        res = self._proxsuite(q, v, rows, task, affine, interval)
        info = res.info
        z = res.x.copy()
        tau, lam_x, lam_z = z[_TAU:].tolist()
        tol = self.active_tol
        active = []
        if lam_z - self.lambda_min <= tol:
            active.append(BOUND_NAMES[0])
        if self._friction:
            if self.mu * lam_z - lam_x <= tol:
                active.append(BOUND_NAMES[1])
            if self.mu * lam_z + lam_x <= tol:
                active.append(BOUND_NAMES[2])
        if self.torque_limit - abs(tau) <= tol:
            active.append(BOUND_NAMES[3])
        vdot = z[:NQ]
        return QPSolution(
            vdot=vdot,
            tau=tau,
            lam=z[_LAM_X:],
            output_acceleration=rows @ vdot + drift,
            active=tuple(active),
            interval=interval,
            iterations=int(info.iter),
        )

    def guarded_torque(
        self, q: np.ndarray | list[float], v: np.ndarray | list[float], desired: float
    ) -> tuple[float, str | None]:
        """:meth:`nearest_torque`, degraded where it has no answer, and what was missed (None
        if nothing): no torque keeps the contact (infeasible), the desired torque clipped to
        the limit; proxsuite did not converge, the QP's optimum in closed form (the desired
        torque clipped to its feasible interval)."""
        try:
            return self.nearest_torque(q, v, desired), None
        except InfeasibleError:
            limit = self.torque_limit
            clipped = limit if desired > limit else -limit if desired < -limit else desired
            return clipped, "no torque keeps the stance contact (QP infeasible)"
        except SolverError:
            interval = self.torque_interval(stance_affine(self.robot, np.array(q), np.array(v)))
            optimum = min(max(desired, interval.low), interval.high)
            return optimum, "proxsuite did not converge; the closed-form optimum was used"

    def nearest_torque(
        self, q: np.ndarray | list[float], v: np.ndarray | list[float], desired: float
    ) -> float:
        """The stance torque nearest to ``desired`` [N m] that keeps the contact.

        The QP of :meth:`solve` with the elbow's acceleration as its one output and, as its
        target, the acceleration ``desired`` would give (eq. (6)): the same torque as
        ``solve(q, v, (0, 0, 0, 1), 0.0, a0_2 + b_2 desired).tau``, from one evaluation of
        the stance terms. No bound binding at the reduced problem's stationary point: that
        point, in closed form; else proxsuite's solve (module docstring).

        Args:
            q: configuration (4,), foot on the ground: a float array or a list of 4 floats
                (a tick's ``tolist``, used without a copy).
            v: velocity (4,), foot at rest (the same).
            desired: the torque a controller asks for [N m].

        Raises:
            PinhopError: the workspace has more than one output row, or ``desired`` is not
                finite.
            InfeasibleError: no torque meets lam_z >= lam_min, the cone and the torque limit.
            SolverError: proxsuite failed on a feasible problem.
        """
        if self.n_outputs != 1:
            raise PinhopError(
                f"nearest_torque on a workspace with n_outputs={self.n_outputs}, expected 1"
            )
        if not math.isfinite(desired):
            raise PinhopError(f"desired={desired!r}, expected a finite torque [N m]")
        state = _state(self.robot, q, v)
        if self._kernel_nearest is not None:
            (_, _, theta1, theta2), (_, _, rate1, rate2) = state
            _NEAREST_IN.pack_into(self._io, _NEAREST_AT, theta1, theta2, rate1, rate2, desired)
            if self._kernel_nearest(self._io_address) == 0:
                return self._io[_NEAREST_FREE]
            affine = self._stance.affine_of(*state)  # the proxsuite route needs its M and h
        else:
            affine = self._stance.affine_of(*state)
            free = self.stationary_torque(affine, desired)
            if free is not None:
                return free
        q, v = (np.array(x, dtype=float) for x in state)
        interval = self._feasible(q, v, affine)
        task = [0.0, 0.0, 0.0, 1.0, 0.0, affine[1] + affine[3] * desired]
        return float(self._proxsuite(q, v, _THETA2_ROWS, task, affine, interval).x[_TAU])

    def stationary_torque(self, affine: tuple[float, ...], desired: float) -> float | None:
        """The reduced problem's stationary torque [N m] of :meth:`nearest_torque` if no
        bound binds there (strictly inside the feasible interval), else None, from the stance
        terms ``affine`` (:meth:`pinhop.contact.pinned.PinnedStance.affine_of`); the compiled
        kernel's ``stance_nearest`` is the same arithmetic in the same order."""
        _, a0_2, _, b_2, l0_x, l0_z, l1_x, l1_z = affine
        low, high = self._bounds(l0_x, l0_z, l1_x, l1_z)
        if low > high:
            return None
        # _reduced for the one row (0, 0, 0, 1), drift 0: e0 = a0_2 - target, e1 = b_2
        target = a0_2 + b_2 * desired
        num, den = self._regularization(affine)
        w = self._weight_list[0]
        num += w * b_2 * (a0_2 + (0.0 - target))
        den += w * b_2 * b_2
        free = -num / den
        return free if low < free < high else None

    def _feasible(self, q: np.ndarray, v: np.ndarray, affine: tuple[float, ...]) -> TorqueInterval:
        """The feasible torques at (q, v) from its stance affine map; raises if empty."""
        interval = self._interval(*affine[4:])
        if interval.empty:
            raise InfeasibleError(
                f"no elbow torque keeps the stance contact at q={q}, v={v}: the bounds "
                f"lambda_min={self.lambda_min} N, mu={self.mu}, torque_limit={self.torque_limit} "
                f"N m allow tau in {interval.per_bound} (intersection empty: "
                f"[{interval.low}, {interval.high}])"
            )
        return interval

    def _proxsuite(
        self,
        q: np.ndarray,
        v: np.ndarray,
        rows: np.ndarray,
        task: list[float],
        affine: tuple[float, ...],
        interval: TorqueInterval,
    ) -> proxsuite.proxqp.dense.Results:
        return solve_proxsuite(self, q, v, rows, task, affine, interval)

    def _set_problem(
        self,
        mass: np.ndarray,
        bias: np.ndarray,
        rows: np.ndarray,
        task: list[float],
    ) -> None:
        set_problem(self, mass, bias, rows, task)

    def _reduced(
        self, affine: tuple[float, ...], task: list[float]
    ) -> tuple[float, float, list[tuple[float, list[float], float, float]]]:
        return reduced(self, affine, task)

    def _regularization(self, affine: tuple[float, ...]) -> tuple[float, float]:
        return regularization(self, affine)

    def _kkt_guess(
        self,
        affine: tuple[float, ...],
        interval: TorqueInterval,
        task: list[float],
        mass: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return kkt_guess(self, affine, interval, task, mass)
