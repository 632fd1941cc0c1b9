"""Running the gait: the plant simulated cycle after cycle under the controller, cut at its
deadlines and the pushes (:func:`run_gait`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pinhop.errors import PlanningError, StateError
from pinhop.gait.controller import GaitController
from pinhop.gait.metrics import CycleMetrics, GaitResult, _cycle_metrics
from pinhop.gait.replanning import _near
from pinhop.gait.tuning import _AFTER_PUSH, _REST_LONGEST, _REST_MIN, SETTLED
from pinhop.plan.gait_plan import GaitPlan
from pinhop.push import Push
from pinhop.robot.model import Acrobot
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Trajectory
from pinhop.world import World

__all__ = ["FAILURES", "run_gait"]
FAILURES = ("slip", "fall", "inconsistent_liftoff", "inconsistent_touchdown")
"""The physical events that end a run (a push, a lift-off or a touchdown does not)."""


def _run_to(
    simulator: Callable[..., Trajectory],
    plant: Acrobot,
    controller: GaitController,
    pieces: list[Trajectory],
    start: tuple[np.ndarray, np.ndarray, float],
    end: float,
    rest: float,
    options: dict[str, Any],
) -> tuple[str, np.ndarray, np.ndarray, float]:
    """Simulate the stance from ``start`` = (q, v, t [s]) to ``end`` [s]; an unplanned flight
    (a push's) still airborne then is simulated to its touchdown, followed by ``rest`` [s] of
    stance (none if 0). The pieces are appended to ``pieces``; returns (outcome, q, v, t) at
    the end, the outcome "ok", a failure event of :data:`FAILURES` or "no touchdown"."""
    q, v, t = start
    phase = "stance"
    stop: tuple[str, ...] = ()
    while True:
        # sampled data: the torque of the last tick acts across an impact until the next
        impulse = pieces[-1].events[-1] if pieces and pieces[-1].events else None
        landed = impulse is not None and (
            impulse.kind == "touchdown"
            or (impulse.kind == "push" and pieces[-1].t_end - impulse.t <= 2 * _AFTER_PUSH)
        )
        hold = float(pieces[-1].tau[-1]) if landed and options["rate"] is not None else None
        piece = simulator(
            plant, controller, q, v, end, phase, t0=t, hold=hold, stop_after=stop, **options
        )
        pieces.append(piece)
        phase, q, v = piece.final
        t = piece.t_end
        last = piece.events[-1].kind if piece.events else None
        if last in FAILURES:
            return str(last), q, v, t
        if phase == "flight" and stop:
            return "no touchdown", q, v, t
        if phase == "stance" and (not stop or rest <= 0):
            return "ok", q, v, t
        if phase == "flight":
            end, stop = t + 1.0, ("touchdown",)
        else:
            end, stop = max(controller.cycle_end, t + rest), ()


def _balance(
    simulator: Callable[..., Trajectory],
    plant: Acrobot,
    controller: GaitController,
    pieces: list[Trajectory],
    state: tuple[np.ndarray, np.ndarray, float],
    start: float,
    options: dict[str, Any],
) -> tuple[str, np.ndarray, np.ndarray, float]:
    """The rest prolonged, _REST_MIN [s] at a time, until the state is back within
    :data:`SETTLED` of x_eq
    (:data:`_REST_LONGEST`); a prolonged rest is a miss. Returns (outcome, q, v, t)."""
    q, v, t = state
    plan = controller.plan
    latest = start + _REST_LONGEST * sum(plan.durations.values())
    outcome, t_rest = "ok", t
    while outcome == "ok" and t < latest - 1e-9:
        x = np.array([q[2], q[3], v[2], v[3]])
        if _near(x, np.concatenate([plan.theta_eq, np.zeros(2)]), SETTLED):
            break
        end = min(t + _REST_MIN, latest)
        outcome, q, v, t = _run_to(
            simulator, plant, controller, pieces, (q, v, t), end, 0.0, options
        )
    if t > t_rest:
        controller.note(t_rest, f"rest prolonged by {t - t_rest:.2f} s to balance at x_eq")
    return outcome, q, v, t


def run_gait(
    plant: Acrobot,
    plan: GaitPlan,
    cycles: int,
    world: World | None = None,
    model: Acrobot | None = None,
    progress: Callable[[str], None] | None = None,
    rate: float | None = 1000.0,
    simulator: Callable[..., Trajectory] = simulate,
    cycle_pushes: Sequence[Sequence[Push]] = (),
    identify: bool = True,
    **simulation: Any,
) -> GaitResult:
    """Simulate ``cycles`` hopping cycles from x_eq at rest, chained without any reset.

    Args:
        plant: the simulated robot (its true Pinocchio dynamics are integrated).
        plan: the gait plan (:func:`pinhop.plan.plan_gait`).
        cycles: number of cycles (>= 1).
        world: the ground and its mu; default ``World(mu=plan.command.mu)`` on flat ground.
        model: the robot the controllers believe in; default the plant.
        progress: called with one line per phase and per cycle, e.g. ``print``.
        rate: control rate [Hz] (sampled data, zero-order hold; default 1 kHz); None runs
            the continuous-time law (the accuracy reference, far slower).
        simulator: the plant's simulator, with the arguments of :func:`pinhop.sim.simulate.simulate`
            (e.g. :func:`pinhop.sim.mujoco.plant.simulate_mujoco`); default pinhop's own.
        cycle_pushes: cycle k's pushes (:class:`pinhop.push.Push`) timed from that cycle's
            start [s] (its phase B's, wherever a prolonged rest put it), k = 0, 1, ...
        identify: let the controller identify the plant from its first phase B and flight
            and re-plan on it (:class:`GaitController`; sampled data only: with ``rate``
            None the record would hold the integrator's stages, not a held torque).
        **simulation: passed to the simulator (``rtol``, ``atol``, ``pushes`` timed from
            the run's start, ...).

    Returns:
        The :class:`GaitResult`; a run that ends in a physical event (slip, fall, inconsistent
        lift-off or touchdown) keeps its log up to there and says so in ``ended``.
    """
    if not (isinstance(cycles, int) and cycles >= 1):
        raise PlanningError(f"cycles={cycles!r}, expected an integer >= 1")
    world = World(mu=plan.command.mu) if world is None else world
    model = plant if model is None else model
    say = progress or (lambda line: None)
    # the record holds the torque between ticks; a continuous-time law has no ticks
    controller = GaitController(model, plan, identify=identify and rate is not None)
    durations = plan.durations
    theta_eq = plan.theta_eq
    q = np.array([0.0, world.ground.height(0.0), theta_eq[0], theta_eq[1]])
    v = np.zeros(4)
    t = 0.0
    parts: list[Trajectory] = []
    metrics: list[CycleMetrics] = []
    ended = "cycles"
    if not all(isinstance(p, Push) and p.t >= 0 for c in cycle_pushes for p in c):
        raise StateError(
            f"cycle_pushes={cycle_pushes!r}, expected per cycle a sequence of pinhop.push.Push "
            "timed from the cycle's start (t >= 0 [s])"
        )
    pushes = list(simulation.pop("pushes", ()))
    options = {"world": world, "progress": say, "rate": rate, **simulation}
    for k in range(cycles):
        say(f"cycle {k + 1}/{cycles}: phase B from t = {t:.3f} s")
        controller.start_cycle(t)
        pieces: list[Trajectory] = []
        start = t
        mine = cycle_pushes[k] if k < len(cycle_pushes) else ()
        options["pushes"] = pushes + [Push(start + p.t, p.impulse) for p in mine]
        # phase B to its release (a push's unplanned flight airborne then lands first)
        outcome = "ok"
        while outcome == "ok" and controller.release_due > t + 1e-9:
            # to the release due, a piece ending just after each push (its re-plan may move
            # the release)
            due = controller.release_due
            ends = [p.t + _AFTER_PUSH for p in options["pushes"] if t <= p.t < due] + [due]
            identified = controller.identification_due  # it may move the release
            end = min(ends + ([identified] if t + 1e-9 < identified < due else []))
            outcome, q, v, t = _run_to(
                simulator, plant, controller, pieces, (q, v, t), end, 0.0, options
            )
            if end == due == controller.release_due:
                break  # at the release (a fixed-step plant, MuJoCo's, ends on its own grid)
        # the plan the lift-off tracks (the identified robot's, once it is)
        report = controller.plan.report()
        if outcome == "ok":
            controller.release(t)
            piece = simulator(
                plant,
                controller,
                q,
                v,
                t + durations["F"] + 1.0,
                "stance",
                t0=t,
                stop_after=("touchdown",),
                **options,
            )
            pieces.append(piece)
            _, q, v = piece.final
            t = piece.t_end  # a soft contact's touchdown ends its piece after the event
            last = piece.events[-1].kind if piece.events else None
            outcome = str(last) if last in FAILURES else "ok"
        if outcome == "ok" and controller.touchdown_t is not None:  # the planned touchdown
            say(f"cycle {k + 1}/{cycles}: phase A from t = {t:.3f} s")
            end = max(controller.cycle_end, controller.phase_a_end + _REST_MIN)
            outcome, q, v, t = _run_to(
                simulator, plant, controller, pieces, (q, v, t), end, _REST_MIN, options
            )
            if outcome == "ok":
                outcome, q, v, t = _balance(
                    simulator, plant, controller, pieces, (q, v, t), start, options
                )
        elif outcome == "ok":
            outcome = "no touchdown"
        part = Trajectory.concatenate(pieces)
        parts.append(part)
        cycle = _cycle_metrics(
            plant,
            part,
            k,
            world,
            report,
            controller.misses,
            controller.touchdown_t,
            controller.release_t,
        )
        cycle.outcome = outcome
        metrics.append(cycle)
        say(
            f"cycle {k + 1}/{cycles}: {outcome}; advance {cycle.advance:.3f} m, flight "
            f"{cycle.flight_time:.3f} s, lift-off {cycle.liftoff_direction_error:+.3f} deg / "
            f"L {100 * cycle.momentum_error_relative:+.2f} %, touchdown "
            f"({cycle.touchdown_error[0]:+.3f}, {cycle.touchdown_error[1]:+.3f}) deg, "
            f"|lam_x|/lam_z <= {cycle.friction_ratio_max:.3f}"
        )
        if outcome != "ok":
            ended = outcome
            break
    trajectory = Trajectory.concatenate(parts)
    return GaitResult(
        trajectory,
        metrics,
        plan,
        list(controller.log),
        world,
        ended,
        plan.report(),
        plant.params,
        model.params,
        controller.identified,
    )
