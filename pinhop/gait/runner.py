"""Running the gait: build the controller on the model, simulate the plant on the controller's
schedule (:mod:`pinhop.gait.schedule`), measure each cycle as it ends (:func:`run_gait`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from pinhop.errors import PlanningError, StateError
from pinhop.gait.controller import GaitController
from pinhop.gait.jobs import Latency
from pinhop.gait.metrics import CycleMetrics, GaitResult, _cycle_metrics
from pinhop.gait.schedule import FAILURES, CycleRun, GaitSchedule
from pinhop.plan.gait_plan import GaitPlan
from pinhop.push import Push
from pinhop.robot.model import Acrobot
from pinhop.sim.scheduled import simulate_scheduled
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Trajectory
from pinhop.world import World

__all__ = ["FAILURES", "run_gait"]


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
    latency: Latency | None = None,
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
        latency: how long the controller's re-plans take on the simulated clock
            (:class:`pinhop.gait.jobs.Latency`; default ``none``, the stopped clock).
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
    controller = GaitController(
        model, plan, identify=identify and rate is not None, latency=latency
    )
    theta_eq = plan.theta_eq
    q = np.array([0.0, world.ground.height(0.0), theta_eq[0], theta_eq[1]])
    if not all(isinstance(p, Push) and p.t >= 0 for c in cycle_pushes for p in c):
        raise StateError(
            f"cycle_pushes={cycle_pushes!r}, expected per cycle a sequence of pinhop.push.Push "
            "timed from the cycle's start (t >= 0 [s])"
        )
    pushes = list(simulation.pop("pushes", ()))
    metrics: list[CycleMetrics] = []

    def measure(run: CycleRun) -> None:
        cycle = _cycle_metrics(
            plant,
            Trajectory.concatenate(run.pieces),
            run.index,
            world,
            run.report,
            controller.misses,
            run.touchdown_t,
            run.release_t,
        )
        cycle.outcome = run.outcome
        metrics.append(cycle)
        say(
            f"cycle {run.index + 1}/{cycles}: {run.outcome}; advance {cycle.advance:.3f} m, "
            f"flight {cycle.flight_time:.3f} s, lift-off {cycle.liftoff_direction_error:+.3f} "
            f"deg / L {100 * cycle.momentum_error_relative:+.2f} %, touchdown "
            f"({cycle.touchdown_error[0]:+.3f}, {cycle.touchdown_error[1]:+.3f}) deg, "
            f"|lam_x|/lam_z <= {cycle.friction_ratio_max:.3f}"
        )

    schedule = GaitSchedule(controller, cycles, plan.durations["F"], say, measure)

    def acting() -> list[Push]:
        """The run's pushes and the current cycle's, timed from its start."""
        k = len(schedule.runs) - 1
        mine = cycle_pushes[k] if k < len(cycle_pushes) else ()
        return pushes + [Push(schedule.cycle_start + p.t, p.impulse) for p in mine]

    pieces = simulate_scheduled(
        plant, controller, schedule.stops(0.0), q, np.zeros(4), 0.0, "stance", simulator,
        acting, world=world, progress=say, rate=rate, **simulation,
    )  # fmt: skip
    return GaitResult(
        Trajectory.concatenate(pieces),
        metrics,
        plan,
        list(controller.log),
        world,
        schedule.ended,
        plan.report(),
        plant.params,
        model.params,
        controller.identified,
        controller.jobs.records,
    )
