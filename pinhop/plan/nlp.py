"""A small NLP assembler over CasADi: named variables and parameters, constraints in named
groups, IPOPT with exact derivatives.

The expressions are CasADi SX (scalar graphs): building the solver takes a few seconds (the
exact Hessian of the Lagrangian), after which an IPOPT iteration of the cycle problem costs
milliseconds; the command enters as parameters, so one built solver serves every command,
continuation stage and re-plan.

The cycle problem (:mod:`pinhop.plan.cycle`) is written as variables and constraint blocks,
each block in a group that says what it means physically (``friction``, ``torque``, ...).
The groups serve the diagnosis of an infeasible command: in *elastic* mode every inequality of
a group may be violated by that group's slack s_g >= 0 (in units of the group's scale), and
IPOPT minimises the sum of the slacks; the groups left with a positive slack are what binds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from pinhop.errors import PlanningError

__all__ = ["GROUP_SCALES", "NLP", "Solution"]


GROUP_SCALES = {
    "dynamics": 1.0,  # equalities (collocation defects, junctions): never relaxed
    "friction": 10.0,  # [N] (and [N s] for the impulse)
    "normal_force": 10.0,  # [N]
    "torque": 10.0,  # [N m]
    "speed_limit": 1.0,  # [rad/s]
    "clearance": 0.05,  # [m]
    "duration": 0.1,  # [s]
    "release": 1.0,  # [N] and [m/s^2]
    "touchdown": 0.1,  # [m/s]
    "posture": 0.1,  # [rad]
}
"""The unit in which each group's slack is counted in elastic mode (only inequalities are
relaxed; the ``dynamics`` group holds equalities)."""


class _IterationCap(ca.Callback):
    """IPOPT's per-iteration callback that stops a solve after ``limit`` iterations (IPOPT's
    own ``max_iter`` is fixed when the solver is built; this cap can change per solve)."""

    def __init__(self, nx: int, ng: int, np_: int) -> None:
        ca.Callback.__init__(self)
        self._sizes = {"x": nx, "lam_x": nx, "g": ng, "lam_g": ng, "lam_p": np_, "f": 1}
        self.limit, self.count = 0, 0
        self.construct("iteration_cap", {})

    def get_n_in(self) -> int:
        return ca.nlpsol_n_out()

    def get_n_out(self) -> int:
        return 1

    def get_name_in(self, i: int) -> str:
        return ca.nlpsol_out(i)

    def get_name_out(self, i: int) -> str:
        return "stop"

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._sizes[ca.nlpsol_out(i)])

    def eval(self, arg: Sequence[ca.DM]) -> list[ca.DM]:
        self.count += 1
        return [ca.DM(1.0 if self.count > self.limit else 0.0)]


@dataclass
class Solution:
    """The raw result of one IPOPT solve.

    Attributes:
        x: the decision vector.
        values: each variable's value, by name, in its declared shape.
        cost: the objective's value.
        status: IPOPT's return status; ``success`` is True for a converged solve.
        iterations: IPOPT iterations.
        slacks: in elastic mode, each group's slack (in units of GROUP_SCALES).
    """

    x: np.ndarray
    values: dict[str, np.ndarray]
    cost: float
    status: str
    success: bool
    iterations: int
    slacks: dict[str, float] = field(default_factory=dict)


class NLP:
    """Variables, grouped constraints and an objective, solved by IPOPT with exact derivatives.

    Args:
        elastic: relax every inequality of every group by that group's slack and minimise the
            slacks (the objective is then only a tie-breaker).
    """

    def __init__(self, elastic: bool = False) -> None:
        self.elastic = elastic
        self._vars: list[tuple[str, ca.SX, tuple[int, int]]] = []
        self._lbx: list[np.ndarray] = []
        self._ubx: list[np.ndarray] = []
        self._x0: list[np.ndarray] = []
        self._g: list[ca.SX] = []
        self._lbg: list[np.ndarray] = []
        self._ubg: list[np.ndarray] = []
        self._cost: ca.SX = ca.SX(0.0)
        self._slacks: dict[str, ca.SX] = {}
        self._params: list[tuple[str, ca.SX, tuple[int, int]]] = []
        self._defaults: dict[str, np.ndarray] = {}
        self._solver: ca.Function | None = None
        self._cap: _IterationCap | None = None

    def variable(
        self, name: str, shape: tuple[int, int], low: object, high: object, init: object = 0.0
    ) -> ca.SX:
        """A decision variable of ``shape`` with bounds and initial guess (broadcast)."""
        if any(name == known for known, _, _ in self._vars):
            raise PlanningError(f"variable {name!r} declared twice")
        sym = ca.SX.sym(name, *shape)
        self._vars.append((name, sym, shape))
        for store, value in ((self._lbx, low), (self._ubx, high), (self._x0, init)):
            store.append(np.broadcast_to(np.asarray(value, dtype=float), shape).ravel(order="F"))
        return sym

    def parameter(
        self, name: str, shape: tuple[int, int] = (1, 1), default: object | None = None
    ) -> ca.SX:
        """A parameter of the problem, given a value at each :meth:`solve` (the solver is
        built once and reused for every value); one with a ``default`` may be left out."""
        sym = ca.SX.sym(name, *shape)
        self._params.append((name, sym, shape))
        if default is not None:
            self._defaults[name] = np.broadcast_to(np.asarray(default, dtype=float), shape)
        return sym

    def _slack(self, group: str) -> ca.SX:
        if group not in GROUP_SCALES:
            raise PlanningError(f"constraint group {group!r}, expected one of {list(GROUP_SCALES)}")
        if group not in self._slacks:
            self._slacks[group] = self.variable(f"slack_{group}", (1, 1), 0.0, np.inf, 0.0)
        return self._slacks[group]

    def constraint(self, group: str, expr: ca.SX, low: object, high: object) -> None:
        """low <= expr <= high (broadcast over expr's shape); equal bounds make an equality."""
        shape = expr.shape
        lo = np.broadcast_to(np.asarray(low, dtype=float), shape).ravel(order="F")
        hi = np.broadcast_to(np.asarray(high, dtype=float), shape).ravel(order="F")
        row = ca.vec(expr)
        inequality = not np.array_equal(lo, hi)
        if self.elastic and inequality:
            slack = self._slack(group) * GROUP_SCALES[group]
            for bound, sign in ((lo, 1.0), (hi, -1.0)):
                finite = np.isfinite(bound)
                if finite.any():
                    index = np.flatnonzero(finite).tolist()
                    self._add(sign * (row[index] - bound[finite]) + slack, 0.0, np.inf)
            return
        self._add(row, lo, hi)

    def _add(self, row: ca.SX, lo: object, hi: object) -> None:
        n = row.shape[0]
        self._g.append(row)
        self._lbg.append(np.broadcast_to(np.asarray(lo, dtype=float), (n,)).copy())
        self._ubg.append(np.broadcast_to(np.asarray(hi, dtype=float), (n,)).copy())

    def minimize(self, expr: ca.SX) -> None:
        """Add expr to the objective."""
        self._cost = self._cost + expr

    def initial_guess(self) -> dict[str, np.ndarray]:
        """The declared initial guesses, by name and shape (to edit before :meth:`solve`)."""
        return self._unpack(np.concatenate(self._x0))

    def _unpack(self, x: np.ndarray) -> dict[str, np.ndarray]:
        values, start = {}, 0
        for name, _, shape in self._vars:
            n = shape[0] * shape[1]
            values[name] = x[start : start + n].reshape(shape, order="F")
            start += n
        return values

    def _build(self, tolerance: float) -> ca.Function:
        cost = self._cost
        if self.elastic:
            cost = 1e-6 * cost + sum(self._slacks.values())
        problem = {
            "x": ca.vertcat(*[ca.vec(sym) for _, sym, _ in self._vars]),
            "p": ca.vertcat(*[ca.vec(sym) for _, sym, _ in self._params]),
            "f": cost,
            "g": ca.vertcat(*self._g),
        }
        self._cap = _IterationCap(
            problem["x"].shape[0], problem["g"].shape[0], problem["p"].shape[0]
        )
        options: dict[str, bool | float | str | ca.Function] = {
            "ipopt.print_level": 0,
            "print_time": False,
            "ipopt.sb": "yes",
            "ipopt.tol": tolerance,
            "iteration_callback": self._cap,
        }
        return ca.nlpsol("cycle", "ipopt", problem, options)

    def solve(
        self,
        parameters: dict[str, object],
        guess: dict[str, np.ndarray] | None = None,
        tolerance: float = 1e-8,
        max_iterations: int = 3000,
    ) -> Solution:
        """Run IPOPT for these parameter values from ``guess`` (by variable name; missing names
        keep their declared guess). The solver is built at the first call (seconds: the exact
        Hessian of the Lagrangian is generated) and reused with the tolerance of that first
        call; ``max_iterations`` holds per call (a capped solve reports
        ``Maximum_Iterations_Exceeded``)."""
        parameters = {**self._defaults, **parameters}
        missing = [name for name, _, _ in self._params if name not in parameters]
        if missing:
            raise PlanningError(f"parameters {missing} not given, expected values for each")
        if self._solver is None:
            self._solver = self._build(tolerance)
        assert self._cap is not None
        self._cap.limit, self._cap.count = max_iterations, 0
        x0 = self.initial_guess()
        for name, value in (guess or {}).items():
            if name in x0:
                x0[name] = np.broadcast_to(np.asarray(value, dtype=float), x0[name].shape)
        start = np.concatenate([v.ravel(order="F") for v in x0.values()])
        lbx, ubx = np.concatenate(self._lbx), np.concatenate(self._ubx)
        start = np.clip(start, lbx, ubx)
        p = np.concatenate(
            [
                np.broadcast_to(np.asarray(parameters[name], dtype=float), shape).ravel(order="F")
                for name, _, shape in self._params
            ]
        )
        result = self._solver(
            x0=start,
            p=p,
            lbx=lbx,
            ubx=ubx,
            lbg=np.concatenate(self._lbg),
            ubg=np.concatenate(self._ubg),
        )
        stats = self._solver.stats()
        x = np.asarray(result["x"]).ravel()
        values = self._unpack(x)
        slacks = {g: float(values[f"slack_{g}"][0, 0]) for g in self._slacks}
        return Solution(
            x=x,
            values=values,
            cost=float(result["f"]),
            status=(
                "Maximum_Iterations_Exceeded"
                if stats["return_status"] == "User_Requested_Stop"
                else str(stats["return_status"])
            ),
            success=bool(stats["success"]),
            iterations=int(stats["iter_count"]),
            slacks=slacks,
        )
