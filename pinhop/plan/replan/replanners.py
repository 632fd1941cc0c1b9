"""The re-planners (:mod:`pinhop.plan.replan`): each solves its problem
(:mod:`pinhop.plan.replan.problems`) from a measured state, refined until the re-planned phases
pass their dense check (:func:`pinhop.plan.dense.refine`), or refuses (None).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from pinhop.plan.command import PlanSettings
from pinhop.plan.dense import Launch, refine
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.margins import Limits
from pinhop.plan.nlp import Solution
from pinhop.plan.replan.problems import (
    B_ITERATIONS,
    REPLAN_ITERATIONS,
    TAIL_ITERATIONS,
    parameters_of,
    problem,
    remaining,
    with_phases,
)
from pinhop.robot.model import Acrobot

__all__ = ["FlightReplanner", "PhaseAReplanner", "PhaseBReplanner", "TailReplanner"]


class _Replanner:
    """What every re-planner shares: its NLP of kind ``_KIND`` (built once per robot and
    settings), the bounds its phases are planned within (:attr:`limits`), and a solve refined
    until the re-planned phases ``_NAMES`` pass their dense check
    (:func:`pinhop.plan.dense.refine`): a re-plan that cannot be made to pass is refused
    (None), as one that does not converge.

    Args:
        robot: the controller's model robot.
        plan: the gait plan.
        margins: the settings whose margins the re-plan keeps (default the plan's); its
            clearance is built into the NLP, the normal-force and friction margins are
            parameters.
    """

    _KIND = ""
    _NAMES: tuple[str, ...] = ()

    def __init__(self, robot: Acrobot, plan: GaitPlan, margins: PlanSettings | None = None) -> None:
        self.robot, self.plan = robot, plan
        margins = margins or plan.settings
        self._built = replace(plan, settings=replace(plan.settings, clearance=margins.clearance))
        self._nlp = problem(robot, self._built, self._KIND)
        self._parameters = parameters_of(robot, replace(plan, settings=margins))
        self.limits = Limits.of(robot, plan.command, margins)
        self.last: Solution | None = None

    def _solve(
        self,
        parameters: dict[str, object],
        guess: dict[str, np.ndarray],
        cap: int,
        base: GaitPlan,
        launch: Launch | None = None,
    ) -> GaitPlan | None:
        """``base`` with the phases ``_NAMES`` solved from ``guess`` (at most ``cap``
        iterations per solve) and refined, or None (:attr:`last` holds the last solve)."""
        tolerance = self.plan.settings.tolerance
        self.last = self._nlp.solve(parameters, guess, tolerance, cap)
        if not self.last.success:
            return None
        values = self.last.values

        def resolve(points: dict[str, np.ndarray]) -> GaitPlan | None:
            nonlocal values
            nlp = problem(self.robot, self._built, self._KIND, extra_points=True)
            self.last = nlp.solve({**parameters, **points}, values, tolerance, cap)
            if not self.last.success:
                return None
            values = self.last.values
            return with_phases(base, values, self._NAMES)

        plan = with_phases(base, values, self._NAMES)
        refined, _ = refine(plan, self.limits, resolve, lambda line: None, self._NAMES, launch)
        return refined


class PhaseAReplanner(_Replanner):
    """Re-plans phase A of ``plan`` from a measured post-impact state.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phase A is the warm start, its theta_eq the goal).
        margins: the settings whose margins the re-plan keeps (clearance, normal-force
            margin, friction margin); default the plan's. The normal-force and friction
            margins are the NLP's parameters, the clearance is built into it.
    """

    _KIND, _NAMES = "A", ("A",)

    def replan(self, x_start: np.ndarray, latest_end: float) -> GaitPlan | None:
        """The plan with phase A re-solved from ``x_start`` (theta, theta_dot), lasting at most
        ``latest_end`` [s] (so that the cycle keeps its time), or None if IPOPT does not
        converge or the result cannot be made to pass its dense check."""
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start).reshape(4, 1),
            "latest_end": latest_end,
        }
        guess = remaining(self.robot, self.plan, "A", 0.0)
        return self._solve(parameters, guess, REPLAN_ITERATIONS, self.plan)


class FlightReplanner(_Replanner):
    """Re-plans the rest of the flight and phase A of ``plan`` from a measured flight state.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its flight and phase A are the warm start, its theta_eq the goal).
    """

    _KIND, _NAMES = "F", ("F", "A")

    def replan(
        self,
        x_start: np.ndarray,
        com: np.ndarray,
        com_velocity: np.ndarray,
        latest_end: float,
        current: GaitPlan | None = None,
        elapsed: float = 0.0,
        since_liftoff: float = 0.0,
        torque: float | None = None,
    ) -> GaitPlan | None:
        """The plan with the flight and phase A re-solved, or None if IPOPT does not converge
        or the result cannot be made to pass its dense check.

        Args:
            x_start: (theta, theta_dot) now (4,) [rad, rad/s].
            com: the CoM relative to the take-off foot (2,) [m] (the foot's ground is the
                take-off ground: the controller is not told the landing ground).
            com_velocity: the CoM velocity (2,) [m/s].
            latest_end: the longest phase A [s] (so that the cycle keeps its time).
            current: the plan being tracked (default ``plan``): its flight after ``elapsed``
                and its phase A are the warm start.
            elapsed: time into ``current``'s flight [s].
            since_liftoff: flight time so far [s] (the swing profile counts from the lift-off).
            torque: the torque now [N m] after the lift-off (the torque is continuous in
                flight); None at the lift-off (the torque may jump there).
        """
        current = self.plan if current is None else current
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start, dtype=float).reshape(4, 1),
            "c0": np.asarray(com, dtype=float).reshape(2, 1),
            "vc0": np.asarray(com_velocity, dtype=float).reshape(2, 1),
            "latest_end": latest_end,
            "theta_td_near": current.knots["F"][:2, -1:],
            "theta_td_plan": self.plan.knots["F"][:2, -1:],
            "since_liftoff": since_liftoff,
            "torque_now": 0.0 if torque is None else torque,
            "torque_continuous": float(torque is not None),
        }
        guess = {
            **remaining(self.robot, current, "A", 0.0),
            **remaining(self.robot, current, "F", elapsed),
            "step": np.array([[self.plan.command.step]]),
        }
        launch = Launch(np.asarray(com, dtype=float), np.asarray(com_velocity, dtype=float))
        return self._solve(parameters, guess, REPLAN_ITERATIONS, self.plan, launch)


class PhaseBReplanner(_Replanner):
    """Re-plans the rest of phase B of ``plan`` from a measured stance state (after a push), to
    the plan's release state, so that the plan's torque step releases the foot as planned.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phase B is the warm start, its release state the goal).
    """

    _KIND, _NAMES = "B", ("B",)

    def replan(
        self,
        x_start: np.ndarray,
        shortest: float,
        longest: float,
        current: GaitPlan | None = None,
        elapsed: float = 0.0,
    ) -> GaitPlan | None:
        """``current`` with phase B re-solved from ``x_start`` to its release state, or None if
        IPOPT does not converge within :data:`B_ITERATIONS` or the result cannot be made to
        pass its dense check (:attr:`last` holds the last solve).

        Args:
            x_start: (theta, theta_dot) now (4,) [rad, rad/s], the foot pinned.
            shortest: the shortest rest of phase B [s].
            longest: the longest rest of phase B [s].
            current: the plan being tracked (default ``plan``): its phase B after ``elapsed``
                is the warm start, its release state the goal.
            elapsed: time into ``current``'s phase B [s].
        """
        current = self.plan if current is None else current
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start, dtype=float).reshape(4, 1),
            "x_liftoff": current.knots["B"][:, -1:],
            "shortest": shortest,
            "longest": longest,
        }
        guess = remaining(self.robot, current, "B", elapsed)
        return self._solve(parameters, guess, B_ITERATIONS, current)


class TailReplanner(_Replanner):
    """Re-plans the cycle's tail from a measured stance state in phase B: the rest of phase B,
    the torque release at a free lift-off state, the flight to the touchdown at the command's
    step near the planned posture, and phase A to rest.

    Args:
        robot: the controller's model robot.
        plan: the gait plan (its phases are the warm start, its theta_eq the goal).
    """

    _KIND, _NAMES = "tail", ("B", "F", "A")

    def __init__(self, robot: Acrobot, plan: GaitPlan) -> None:
        super().__init__(robot, plan)
        self._parameters.update(
            theta_td_near=plan.knots["F"][:2, -1:], theta_td_plan=plan.knots["F"][:2, -1:]
        )

    def replan(
        self,
        x_start: np.ndarray,
        shortest: float,
        longest: float,
        latest_end: float,
        current: GaitPlan | None = None,
        elapsed: float = 0.0,
    ) -> GaitPlan | None:
        """The plan with phases B, F and A re-solved from ``x_start``, or None if IPOPT does
        not converge or the result cannot be made to pass its dense check (:attr:`last` holds
        the last solve).

        Args:
            x_start: (theta, theta_dot) now (4,) [rad, rad/s], the foot pinned.
            shortest: the shortest rest of phase B [s].
            longest: the longest rest of phase B [s].
            latest_end: the longest phase A [s].
            current: the plan being tracked (default ``plan``): its phase B after ``elapsed``,
                its flight and phase A are the warm start.
            elapsed: time into ``current``'s phase B [s].
        """
        current = self.plan if current is None else current
        parameters = {
            **self._parameters,
            "x_start": np.asarray(x_start, dtype=float).reshape(4, 1),
            "shortest": shortest,
            "longest": longest,
            "latest_end": latest_end,
        }
        guess = {
            **remaining(self.robot, current, "A", 0.0),
            **remaining(self.robot, current, "F", 0.0),
            **remaining(self.robot, current, "B", elapsed),
        }
        return self._solve(parameters, guess, TAIL_ITERATIONS, self.plan)
