"""The gait controller's re-planners at work: the flight re-planned from the measured lift-off,
phase A from a touchdown off the plan, phase B after a push, and the checks that a re-planned
phase can be tracked (:class:`pinhop.gait.controller.GaitController` delegates to these).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from pinhop.control.landing import LandingClock
from pinhop.control.tracking import PhaseTracker
from pinhop.errors import PlanningError
from pinhop.gait.tuning import (
    _PUSHED_A_LONGEST,
    _PUSHED_B_SHIFT,
    _REST_LONGEST,
    _REST_MIN,
    PHASE_A_MARGINS,
    QP_FRICTION,
    REPLAN_THRESHOLD,
)
from pinhop.plan.replan import (
    LEAST_LEFT,
    PhaseAReplanner,
)
from pinhop.sim.trajectory import Event

if TYPE_CHECKING:
    from pinhop.gait.controller import GaitController


def replan_flight(
    controller: GaitController,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    reference: np.ndarray | None,
    torque: float | None,
    may_jump: bool = False,
) -> bool:
    """The rest of the flight and phase A re-planned together from the state at t
    (:class:`pinhop.plan.replan.FlightReplanner`) when it is off ``reference`` (the
    tracked flight's state now) by more than :data:`REPLAN_THRESHOLD`: a plant that is
    not the model launches with another CoM velocity and L, and lands in the nominal
    touchdown posture with post-impact rates from which no phase A exists (m2 + 5 %:
    +0.53 rad/s in theta1dot), and its flight is not the model's. Near the reference, or
    if the re-plan fails (a miss), the tracked flight is kept; no reference: always
    re-planned. ``torque``: the torque now, after the lift-off (a re-plan in flight
    continues it); None at the lift-off. ``may_jump``: if no re-plan continues the
    torque, one that lets it jump now (a miss). True if re-planned."""
    model = controller.model
    x = np.array([q[2], q[3], v[2], v[3]])
    if reference is not None and _near(x, reference):
        return False
    latest = controller.cycle_end - t - controller._landing.remaining(q, v) - controller._rest_min
    com = model.com(q) - controller._foot_liftoff
    elapsed = controller._landing.progress(t - controller._flight_start, q, v)[0]
    args = (x, com, model.com_velocity(q, v), latest, controller._flight_plan, elapsed)
    replanned = controller._flight_replanner.replan(*args, t - controller.t_mode, torque)
    if replanned is None and may_jump and torque is not None:
        replanned = controller._flight_replanner.replan(*args, t - controller.t_mode, None)
        if replanned is not None:
            controller._miss(t, f"flight re-planned with the torque jumping from {torque:.2f} N m")
    if replanned is None:
        controller._miss(t, "flight re-plan failed; the tracked flight is kept")
        return False
    try:
        flight = controller._tracker(replanned, "F")
        expected_a = controller._tracker(replanned, "A")
    except PlanningError as error:
        controller._miss(t, f"{error}; the tracked flight is kept")
        return False
    controller.trackers["F"], controller._expected_a = flight, expected_a
    controller._flight_plan, controller._flight_start = replanned, t
    controller._landing = LandingClock(model, replanned, controller._foot_liftoff[1])
    controller._a_plan = replanned
    return True


def replan_phase_a(controller: GaitController, event: Event) -> None:
    """Phase A re-planned from the post-impact state (:mod:`pinhop.plan.replan`) when it
    is off the planned phase A's start by more than :data:`REPLAN_THRESHOLD`; the
    planned phase A (the nominal one, or the flight re-plan's), with its feedback, near
    the plan or if the re-plan fails."""
    v_plus = event.info["v_plus"]
    x = np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
    controller.trackers["A"] = controller._expected_a
    if _near(x, controller._expected_a.x_ref[0]):
        return
    latest = controller.cycle_end - event.t - _REST_MIN
    controller._track_replanned_a(event.t, x, latest)


def off_plan(controller: GaitController, event: Event) -> bool:
    """Handle an event the plan does not have (True if handled): a push that releases
    the foot (at the torque step, taken as the lift-off), a lift-off outside the release
    (an unplanned flight begins), the touchdown of an unplanned flight (the interrupted
    phase resumes), a push the foot holds in phase A (phase A re-planned)."""
    released = event.kind == "push" and event.info["released"]
    if released and controller.mode == "release":
        controller._miss(event.t, "a push released the foot at the torque step: the lift-off")
        controller.on_event(Event("liftoff", event.t, event.q, event.info["v_plus"], {}))
    elif released or (event.kind == "liftoff" and controller.mode != "release"):
        cause = "a push released the foot" if released else "unplanned lift-off"
        controller._miss(event.t, f"{cause}: unplanned flight, the elbow held")
        controller._interrupted = (controller.mode, controller.t_mode)
        controller._retouch_ground = float(controller.model.foot_position(event.q)[1])
        controller._enter(event.t, "unplanned")
    elif event.kind == "touchdown" and controller.mode == "unplanned":
        controller._resume(event)
    elif event.kind == "push" and controller.mode == "A":
        controller._replan_pushed_a(event)
    elif event.kind == "push" and controller.mode == "B":
        controller._replan_pushed_b(event)
    else:
        return False
    return True


def resume(controller: GaitController, event: Event) -> None:
    """The touchdown of an unplanned flight: the interrupted phase resumes from the
    post-impact state (module docstring)."""
    assert controller._interrupted is not None  # set with the mode
    mode, t_mode = controller._interrupted
    controller._interrupted = None
    airborne = 1e3 * (event.t - controller.t_mode)
    controller._miss(event.t, f"touchdown of the unplanned flight after {airborne:.1f} ms")
    controller._enter(event.t, mode)
    if mode != "rest":
        controller.t_mode = t_mode  # the cycle clock: the phase goes on at its own time
    if mode == "A":
        controller._replan_pushed_a(event)
    elif mode == "B":
        controller._replan_pushed_b(event)


def replan_pushed_b(controller: GaitController, event: Event) -> None:
    """The rest of phase B re-planned from the state after a push the foot held (or its
    unplanned flight's touchdown) at event.t, when it is off the tracked reference by
    more than :data:`REPLAN_THRESHOLD`: phase B's TVLQR otherwise lets a pushed theta1
    drift (0.008 -> 0.117 rad by the release), and the torque step does not release
    cleanly. First to this cycle's release state (:class:`pinhop.plan.replan.
    PhaseBReplanner`), else with the release, the flight and phase A
    (:class:`pinhop.plan.replan.TailReplanner`; phase A as long as planned), releasing up
    to :data:`_PUSHED_B_SHIFT` earlier or later than due, the cycle as much shorter or
    longer. If both fail (a miss) the tracked phase B goes on."""
    v_plus = event.info["v_plus"]
    x = np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
    elapsed = event.t - controller.t_mode
    if not _near(x, controller.trackers["B"].reference(elapsed)[0]):
        controller._replan_b(event.t, x, elapsed)


def replan_b(controller: GaitController, t: float, x: np.ndarray, elapsed: float) -> None:
    """The rest of phase B re-planned from x = (theta, theta_dot) at t [s], ``elapsed``
    [s] into phase B (:meth:`_replan_pushed_b`)."""
    left, current = controller.release_due - t, controller._cycle_plan
    shortest, longest = max(left - _PUSHED_B_SHIFT, LEAST_LEFT), left + _PUSHED_B_SHIFT
    names: tuple[str, ...] = ("B",)
    replanned = controller._b_replanner.replan(x, shortest, longest, current, elapsed)
    if replanned is None:
        latest, names = current.durations["A"], ("B", "F", "A")
        tail = controller._tail_replanner
        replanned = tail.replan(x, shortest, longest, latest, current, elapsed)
    otherwise = "the tracked phase B goes on"
    if replanned is None:
        controller._miss(t, f"phase B re-plan failed; {otherwise}")
        return
    try:
        trackers = {name: controller._tracker(replanned, name) for name in names}
    except PlanningError as error:
        controller._miss(t, f"{error}; {otherwise}")
        return
    later = t + trackers["B"].duration - controller.release_due
    how = "to the planned lift-off" if len(names) == 1 else "with the flight and phase A"
    controller._miss(t, f"phase B re-planned {how}, releasing {later:+.3f} s later")
    controller.trackers["B"], controller.t_mode, controller._cycle_plan = (
        trackers["B"],
        t,
        replanned,
    )
    if len(names) > 1:
        controller._cycle_f, controller._expected_a = trackers["F"], trackers["A"]
        controller._a_plan = replanned
    controller.release_due += later
    for name in names[1:]:
        controller.cycle_end += replanned.durations[name] - current.durations[name]
    controller.cycle_end += later


def replan_pushed_a(controller: GaitController, event: Event) -> None:
    """Phase A re-planned from the state after a push (or its unplanned flight's
    touchdown) at event.t: to x_eq at rest as after the touchdown, in at most
    :data:`_PUSHED_A_LONGEST` planned phase A durations, ending before the cycle's longest
    rest (:data:`_REST_LONGEST`; run_gait prolongs the cycle); if the re-plan fails (a
    miss) the tracked phase A goes on."""
    v_plus = event.info["v_plus"]
    x = np.array([event.q[2], event.q[3], v_plus[2], v_plus[3]])
    controller._track_replanned_a(event.t, x, controller._longest_a(event.t))


def longest_a(controller: GaitController, t: float) -> float:
    """The longest phase A from t [s]: :data:`_PUSHED_A_LONGEST` planned phase A
    durations, ending before the cycle's longest rest (:data:`_REST_LONGEST`)."""
    period = sum(controller.plan.durations.values())
    longest = controller.cycle_end + (_REST_LONGEST - 1.0) * period - t - _REST_MIN
    return min(_PUSHED_A_LONGEST * controller._expected_a.duration, longest)


def track_replanned_a(controller: GaitController, t: float, x: np.ndarray, latest: float) -> None:
    """Phase A re-planned from x = (theta, theta_dot) at t [s] and tracked from t: the
    first re-plan that converges and that the stance QP can follow (:meth:`_trackable`),
    with the margins of :data:`PHASE_A_MARGINS` in turn, each lasting at most ``latest``
    [s], then as long as a pushed phase A (:meth:`_longest_a`). One that gives up a margin
    of the plan's or the cycle's time is a miss; if none is found the tracked phase A goes
    on (a miss)."""
    longest = max(latest, controller._longest_a(t))
    planned = controller._a_plan.settings
    for normal, clearance in PHASE_A_MARGINS:
        settings = replace(
            planned,
            normal_force_margin=planned.normal_force_margin if normal is None else normal,
            clearance=planned.clearance if clearance is None else clearance,
        )
        replanner = PhaseAReplanner(controller.model, controller._a_plan, settings)
        for duration in dict.fromkeys((latest, longest)):
            replanned = replanner.replan(x, duration)
            if replanned is None:
                continue
            try:
                tracker = controller._tracker(replanned, "A")
            except PlanningError:
                continue
            if not controller._trackable(tracker):
                continue
            given_up = [f"clearance {clearance} m"] if clearance is not None else []
            given_up += [f"up to {duration:.2f} s"] if duration > latest else []
            if given_up:
                controller._miss(t, f"phase A re-planned with {', '.join(given_up)}")
            controller.trackers["A"], controller.t_mode = tracker, t
            return
    controller._miss(t, "phase A re-plan failed; the tracked phase A goes on")


def trackable(controller: GaitController, tracker: PhaseTracker) -> bool:
    """Whether the model's closed-loop response to a re-planned phase A (the tracker's
    reference, on its 1 ms grid) keeps lam_z >= lam_min, the stance QP's cone
    (:data:`QP_FRICTION`) and the torque limit: a re-plan that uses its bounds fully can
    break them between its knots (after a 1.3 cm step down one swung link 2 through a
    torque reversal inside one 50 ms interval; the QP clipped it and the foot slipped)."""
    x, u = tracker.x_ref, tracker.u_ref
    base = np.zeros((len(u), 2))
    rows = controller._stance.solve_many(
        np.hstack([base, x[:, :2]]), np.hstack([base, x[:, 2:]]), u
    )
    lam_x, lam_z = rows[:, 2], rows[:, 3]
    cone = QP_FRICTION * controller.plan.command.mu * lam_z
    return bool(
        np.all(lam_z >= controller.qp.lambda_min)
        and np.all(np.abs(lam_x) <= cone)
        and np.all(np.abs(u) <= controller.model.torque_limit)
    )


def _near(
    x: np.ndarray, reference: np.ndarray, threshold: tuple[float, float] = REPLAN_THRESHOLD
) -> bool:
    """x = (theta, theta_dot) within ``threshold`` (angles [rad], rates [rad/s]) of
    ``reference``."""
    off = np.abs(x - reference)
    return bool(np.all(off[:2] <= threshold[0]) and np.all(off[2:] <= threshold[1]))
