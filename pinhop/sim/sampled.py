"""Sampled-data simulation: the controller at a fixed rate, its torque held between ticks.

The controller is called once per tick, at t_k = k / rate (k integer, the grid anchored at
t = 0), and its torque is held until the next tick (zero-order hold), across any event. Between
ticks a fixed-step explicit Runge-Kutta method integrates the plant's dynamics in ``substeps``
equal steps per tick, aligned with the ticks: the stance as the pinned robot (eq. (6)), the
flight as the free robot. The method is Dormand-Prince's order-5 formula at a fixed step (no
error estimate; :data:`pinhop.compiled.DP5_A`), chosen on measurement: at 1 kHz with one step per
tick, on a stance swung by a 60 N m push-off (theta2ddot up to 230 rad/s^2), classical RK4 stays
within 8e-9 of DOP853 at rtol 1e-13 over 40 ms and grows past 1e-8, while this method stays
within 2e-12 (tests/sim/test_sampled.py holds it to 1e-8 and 1e-9 s over whole
stance-flight-stance runs).

Two routes compute the steps, with the same results to rounding (tests/compiled/test_kernel.py:
1e-10 in the state, 1e-9 s in the event times): the robot's compiled kernel
(:mod:`pinhop.compiled`), used wherever it loads, where one C call takes the steps from a tick to
the next with their event tests and one more sets a tick's torque; and Pinocchio's (the reference,
and the route where no C compiler is found), the same entries in Python: the stance's inner stages
by ABA on the fixed-base arm (:meth:`pinhop.contact.pinned.PinnedStance.accelerations`), its step
end with lam by the crba/nle route (:meth:`pinhop.contact.pinned.PinnedStance.affine`), the flight
by the free robot's ABA. Each step writes one row of the run's log
(:data:`pinhop.compiled.LOG_COLUMNS`): the end state, its derivative and lam under the held
torque, their affine maps of the torque, the elbow and the tip, the event functions; at a tick
the row's start derivative, lam and torque are rewritten for the new torque from those maps
(eq. (6) is affine in tau: no dynamics pass).

Events inside a step (touchdown, slip, fall, lift-off by lam_z reaching 0) are found by a sign
change of their functions between the step's ends and located by Brent's method on the step
length of the step map from the step's start (to 1e-13 s); the event is applied to that
integrated state, and the rest of the tick runs from it with the same held torque. A sign
change that comes and goes within one step is not seen (as with any step-end test). At a tick
in stance the new torque may need lam_z < 0 (a lift-off at that tick, checked for consistency
with the new torque in flight) or leave the friction cone (a slip at that tick). A step that
ends in a state that is not finite ends the run with a SimulationError.

The log has a sample at every step end (a tick sample carries the new torque, its acceleration
and force); the dense output is the cubic Hermite of each step from its end states and the
derivatives under that step's torque.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.optimize import brentq

from pinhop.compiled.expressions import WIDTH
from pinhop.compiled.source import surface_parameters
from pinhop.errors import SimulationError
from pinhop.push import Push
from pinhop.robot.model import Acrobot
from pinhop.sim.hybrid import (
    HYSTERESIS_LAM,
    HYSTERESIS_Z,
    Controller,
    checked_torque,
    handle_event,
    handle_push,
    record_event,
    stance_start,
)
from pinhop.sim.routes import _G, _LAMS, _ROW_BYTES, _T, SampledLog, Step, _Route
from pinhop.sim.trajectory import Event, Segment, Trajectory
from pinhop.world import World

__all__ = ["simulate_sampled"]

_TICK_TOL = 1e-12  # [s] an event this close before a tick is taken as at the tick
_XTOL = 1e-13  # [s] event location tolerance of Brent's method


def _kinds(phase: str, world: World, on_surface: bool) -> tuple[list[str], list[float]]:
    """The events of a phase's surfaces, in the order of their functions, and the functions'
    parameters (:func:`pinhop.compiled.surface_parameters`)."""
    if phase == "flight":
        shift = HYSTERESIS_Z if on_surface else 0.0
        kinds, code = ["fall:elbow", "fall:tip", "touchdown"], 2
    else:
        shift = HYSTERESIS_LAM if on_surface else 0.0
        kinds, code = ["fall:elbow", "fall:tip", "liftoff"], 0
        if math.isfinite(world.mu):
            kinds, code = [*kinds, "slip", "slip"], 1
    return kinds, surface_parameters(code, world.mu, shift, world.ground)


def simulate_sampled(
    robot: Acrobot,
    controller: Controller,
    world: World,
    q: np.ndarray,
    v: np.ndarray,
    t0: float,
    t_end: float,
    phase: str,
    rate: float,
    substeps: int,
    hold: float | None,
    max_events: int,
    progress: Callable[[str], None] | None,
    stop_after: Sequence[str],
    pushes: list[Push],
    route: str = "auto",
) -> Trajectory:
    """The sampled-data run of :func:`pinhop.sim.simulate.simulate` (inputs checked there);
    ``route``: one of :data:`ROUTES`."""
    log = SampledLog(math.ceil((t_end - t0) * rate * substeps) + 8)
    plant = _Route(robot, route, log)
    limit, mu = robot.torque_limit, world.mu
    on_event = getattr(controller, "on_event", None)
    dt = 1.0 / rate
    k = math.ceil(t0 * rate - 1e-9)  # the first tick at or after t0
    tick_now = abs(k * dt - t0) <= _TICK_TOL or hold is None
    if abs(k * dt - t0) <= _TICK_TOL:
        k += 1
    y_full = q.tolist() + v.tolist()
    tau, saturated = 0.0, False
    if hold is not None:
        tau, saturated = min(max(hold, -limit), limit), abs(hold) > limit
    t = float(t0)
    segments: list[Segment] = []
    events: list[Event] = []
    on_surface = False
    while True:  # one phase per pass
        flight = phase == "flight"
        step = plant.flight_step if flight else plant.stance_step
        surfaces, tick, advance = plant.surfaces, plant.tick, plant.advance
        kinds, parameters = _kinds(phase, world, on_surface)
        p = plant.bind_phase(parameters)
        if not flight:
            y_full[4] = y_full[5] = 0.0
        log.rows[0, :8] = y_full
        if log.n + 2 >= log.rows.shape[0]:
            log.grow()
        n = start = log.n = log.n + 1
        log.phases.append((n, phase))
        if tick_now:
            tau, saturated = checked_torque(
                controller, limit, t, np.array(y_full[:4]), np.array(y_full[4:]), phase
            )
        log.ticks.append((n, saturated))
        base, flat, rows = log.base, log.flat, log.rows
        step(base, base + n * _ROW_BYTES, tau, 0.0)
        surfaces(p, base + n * _ROW_BYTES)
        rows[n, _T] = t
        o = n * WIDTH
        kind = (
            None if flight else stance_start(flat[o + _LAMS], flat[o + _LAMS + 1], mu, on_surface)
        )
        t_push = pushes[0].t if pushes else math.inf
        if kind is None and t_push <= t:
            kind = "push"
        while kind is None and t < t_end:  # the hot loop: comparisons, not min/max calls
            t_next = k * dt
            if t_end < t_next:
                t_next = t_end
            if t_push < t_next:
                t_next = t_push
            steps = math.ceil((t_next - t) / dt * substeps - 1e-9)
            if steps < 1:
                steps = 1
            while n + steps + 2 >= len(rows):
                log.grow()
                base, flat, rows = log.base, log.flat, log.rows
            done = advance(flight, p, base, n, t, t_next, steps)
            if done == steps:
                n += steps
                t = t_next
            elif done < 0:
                n -= done
                raise SimulationError(
                    f"state became non-finite at t={rows[n, _T]}: q={rows[n, :4]}, v={rows[n, 4:8]}"
                )
            else:  # step `done` crossed an event surface: locate the event in it
                n += done
                t, t_full = float(rows[n, _T]), float(rows[n + 1, _T])
                g0, g1 = rows[n, _G : _G + len(kinds)].tolist(), rows[n + 1, _G : _G + len(kinds)]
                crossed = [i for i, (a, b) in enumerate(zip(g0, g1, strict=True)) if b < 0 <= a]
                h = t_full - t
                start_row, row = base + n * _ROW_BYTES, base + (n + 1) * _ROW_BYTES
                s, i_hit = _locate(step, surfaces, p, flat, start_row, row, (n + 1) * WIDTH,
                                   h, tau, crossed, g0)  # fmt: skip
                step(start_row, row, tau, s)  # the event state
                surfaces(p, row)
                n += 1
                t = t + s if s < h else t_full
                rows[n, _T] = t
                kind = kinds[i_hit]
            log.n = n
            if kind is None and t == t_push:
                kind = "push"
            if kind is None and t >= k * dt - _TICK_TOL and t < t_end:  # a tick: new torque
                k += 1
                y = rows[n, :8].copy()  # the controller's own (q, v): one copy, two views
                tau, saturated = checked_torque(controller, limit, t, y[:4], y[4:], phase)
                tick(p, base + n * _ROW_BYTES, tau)
                log.ticks.append((n, saturated))
                if not flight:
                    o = n * WIDTH
                    kind = stance_start(flat[o + _LAMS], flat[o + _LAMS + 1], mu, on_surface)
        segments.append(log.segment(phase, start))
        y_full = log.rows[n, :8].tolist()
        lam = log.rows[n, _LAMS : _LAMS + 2].copy()
        if kind is None:  # ran to t_end
            break
        qe, ve = np.array(y_full[:4]), np.array(y_full[4:])
        if kind == "push":
            event, next_phase = handle_push(robot, world, phase, pushes.pop(0), qe, ve)
        else:

            def flight_torque(held: tuple[float, bool] = (tau, saturated)) -> tuple[float, bool]:
                return held  # the tick's torque, held on after a lift-off

            event, next_phase = handle_event(
                robot, world, kind, phase, t, qe, ve, lam, flight_torque
            )  # fmt: skip
        record_event(events, event, phase, next_phase, max_events, progress, on_event)
        if next_phase is None:
            break
        if kind in ("push", "touchdown"):
            y_full = y_full[:4] + event.info["v_plus"].tolist()
        if next_phase == "stance":
            y_full[1] = world.ground.height(y_full[0])
        on_surface = on_surface if next_phase == phase else True
        phase = next_phase
        tick_now = t >= k * dt - _TICK_TOL and t < t_end
        if tick_now:
            k += 1
        if t >= t_end or event.kind in stop_after:
            break
    traj = Trajectory(log.samples(), events, segments)
    traj.final = (phase, np.array(y_full[:4]), np.array(y_full[4:]))
    return traj


def _locate(
    step: Step,
    surfaces: Callable[[int, int], int],
    p: int,
    flat: memoryview,
    start: int,
    row: int,
    o: int,
    h: float,
    tau: float,
    crossed: list[int],
    g0: list[float],
) -> tuple[float, int]:
    """(s, i): the earliest event i among ``crossed`` at step length s in [0, h] [s], the
    step from the row at address ``start`` written to the row at ``row`` (offset ``o`` in
    ``flat``) for each trial length."""

    def at(s: float, i: int) -> float:
        step(start, row, tau, s)
        surfaces(p, row)
        return float(flat[o + _G + i])

    best = (h, crossed[0])
    for i in crossed:
        if g0[i] == 0.0:
            return 0.0, i
        s = brentq(at, 0.0, h, args=(i,), xtol=_XTOL, rtol=1e-15)
        best = min(best, (s, i))
    return best
