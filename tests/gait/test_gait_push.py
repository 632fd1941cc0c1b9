"""The gait under pushes in stance (issue 11, category b): a push that lifts the foot off the
ground in phase B or phase A starts an *unplanned* flight, which the controller recognises (it
is not the planned release): it holds the elbow (or chooses its torque for the re-touchdown's
cone: tests/control/test_retouch.py), and at the touchdown the interrupted phase
resumes from the post-impact state with the cycle clock kept. Before this, the re-touchdown
was taken for the planned one (phase A began in the middle of phase B) and the cycle stopped
without its hop. A push the pinned foot answers inside the cone leaves the foot down.

Each run is checked against the contact's physics: lam_z >= lam_min and |lam_x| <= mu lam_z
at the stance samples (the logged ones and 1 ms dense ones), every touchdown impulse pushes
and lies in the cone, and each cycle advances at least half the step."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from pinhop.campaign.disturbances import TrialSpec
from pinhop.campaign.trials import run_trial_gait
from pinhop.errors import StateError
from pinhop.gait import GaitResult, run_gait
from pinhop.gait.tuning import PUSHED_B_SHIFT, SETTLED
from pinhop.push import Push, push_response


def _run(robot, plan, phase: str, s: float, impulse: tuple[float, float]) -> GaitResult:
    """Two cycles with one push s [s] into cycle 0's phase ``phase`` ("B" or "A")."""
    d = plan.durations
    t = s + (0.0 if phase == "B" else d["B"] + d["F"])
    return run_gait(robot, plan, 2, pushes=[Push(t, impulse)])


def _push(result: GaitResult):
    [push] = result.trajectory.events_of("push")
    return push


def _assert_physical(result: GaitResult, plan, robot) -> None:
    """The run's two cycles, each within the contact's physics and advancing >= half a step."""
    mu, lam_min = plan.command.mu, plan.lambda_min()
    assert result.ended == "cycles" and len(result.cycles) == 2
    period = sum(plan.durations.values())
    for cycle in result.cycles:
        assert cycle.outcome == "ok"
        assert cycle.lambda_z_min >= lam_min
        assert cycle.friction_ratio_max <= mu
        assert cycle.advance >= 0.5 * plan.command.step
        assert cycle.t_end - cycle.t_start <= 2.0 * period
    touchdowns = result.trajectory.events_of("touchdown")
    for event in touchdowns:
        lam_x, lam_z = event.info["impulse"]
        assert lam_z > 0.0 and abs(lam_x) <= mu * lam_z
    for push in result.trajectory.events_of("push"):  # the foot's answer: the cone, or none
        lam_x, lam_z = push.info["contact_impulse"]
        assert abs(lam_x) <= mu * lam_z or lam_x == lam_z == 0.0


def _misses(result: GaitResult) -> list[tuple[str, str]]:
    return [(m["mode"], m["what"]) for c in result.cycles for m in c.misses]


@pytest.mark.parametrize(
    ("phase", "s", "impulse"),
    [("B", 0.3, (0.0, 0.1)), ("A", 0.2, (0.0, 0.1))],
    ids=["phase B", "phase A"],
)
def test_a_push_that_releases_the_foot_is_an_unplanned_flight_and_the_gait_goes_on(
    gait_robot, gait_plan, phase, s, impulse
):
    result = _run(gait_robot, gait_plan, phase, s, impulse)
    push = _push(result)
    assert push.info["released"]  # the pinned foot would need the ground to pull
    _assert_physical(result, gait_plan, gait_robot)
    # the flight it started, its touchdown, and the phase resumed after it
    events = result.trajectory.events
    k = events.index(push)
    landing = events[k + 1]
    assert landing.kind == "touchdown" and 0.0 < landing.t - push.t < 0.05
    modes = [m for _, m in result.modes]
    j = [t for t, _ in result.modes].index(push.t)
    assert modes[j - 1 : j + 2] == [phase, "unplanned", phase]
    assert result.modes[j + 1][0] == landing.t
    traj = result.trajectory
    airborne_samples = (traj.t > push.t) & (traj.t < landing.t)
    assert airborne_samples.any() and np.all(traj.phase[airborne_samples] == "flight")
    assert np.all(result.sample_labels()[airborne_samples] == "flight")
    airborne = f"{1e3 * (landing.t - push.t):.1f} ms"
    assert _misses(result)[:2] == [
        (phase, "a push released the foot: unplanned flight, the elbow held"),
        ("unplanned", f"touchdown of the unplanned flight after {airborne}"),
    ]
    # the cycle's touchdown is the planned one, not the push's
    first = result.cycles[0]
    assert first.t_liftoff < first.t_touchdown != landing.t
    if phase == "B":  # the cycle clock kept: the lift-off at the plan's torque step, as
        # early or late as the rest of phase B re-planned from the re-touchdown says
        assert landing.t < first.t_liftoff
        [replan] = [m for m in first.misses if m["what"].startswith("phase B re-planned")]
        later = float(re.fullmatch(r".*releasing ([-+]\d\.\d{3}) s later", replan["what"])[1])
        assert replan["t"] == landing.t and abs(later) <= PUSHED_B_SHIFT
        release = gait_plan.durations["B"] + later
        assert first.t_liftoff == pytest.approx(release, abs=2e-3)
    else:
        assert first.t_touchdown < push.t


def test_a_push_answered_inside_the_cone_leaves_the_foot_down(gait_robot, gait_plan):
    result = _run(gait_robot, gait_plan, "B", 0.3, (0.0, -0.2))
    push = _push(result)
    assert not push.info["released"]
    lam_x, lam_z = push.info["contact_impulse"]
    assert lam_z > 0.0 and abs(lam_x) <= gait_plan.command.mu * lam_z
    # the ground took the push's vertical part (and more: the foot's moment arm) at rest
    response = push_response(gait_robot, push.q, push.v, np.array((0.0, -0.2)), "stance", 1.0)
    assert np.all(push.info["v_plus"][:2] == 0.0)
    assert np.abs(push.info["v_plus"] - response.v_plus).max() < 1e-12
    _assert_physical(result, gait_plan, gait_robot)
    assert "unplanned" not in [m for _, m in result.modes]
    assert [e.kind for e in result.trajectory.events] == [
        "push",
        "liftoff",
        "touchdown",
        "liftoff",
        "touchdown",
    ]
    assert not math.isnan(result.cycles[0].flight_time)


def test_a_rest_a_push_left_off_x_eq_is_prolonged_and_pushes_keep_to_their_cycles(
    gait_robot, gait_plan
):
    """A push held by the foot late in phase A leaves the cycle's end off x_eq: the rest goes
    on until the state is back near it, so cycle 1 starts from rest at x_eq, later than
    planned; cycle 1's push, timed from its cycle's start, comes that much later too."""
    d = gait_plan.durations
    period = sum(d.values())
    late_a = Push(d["B"] + d["F"] + 1.383, (0.058, -0.231))
    # a null push in the flight: an event at a known time, no effect (in phase B it would
    # re-plan the rest of the phase from a state within SETTLED, not REPLAN_THRESHOLD, of it)
    marker = Push(d["B"] + 0.5 * d["F"], (0.0, 0.0))
    result = run_gait(gait_robot, gait_plan, 2, cycle_pushes=[[late_a], [marker]])
    _assert_physical(result, gait_plan, gait_robot)
    first, second = result.cycles
    [note] = [m for m in first.misses if m["what"].startswith("rest prolonged")]
    assert note["mode"] == "rest"
    assert first.t_end - first.t_start > period + 0.1
    assert second.t_start == first.t_end
    assert second.t_end - second.t_start == pytest.approx(period, abs=2e-3)
    traj = result.trajectory
    k = np.searchsorted(traj.t, second.t_start)
    x = np.concatenate([traj.q[k, 2:] - gait_plan.theta_eq, traj.v[k, 2:]])
    assert np.all(np.abs(x[:2]) <= SETTLED[0])
    assert np.all(np.abs(x[2:]) <= SETTLED[1])
    pushes = traj.events_of("push")
    assert [p.t for p in pushes] == [late_a.t, second.t_start + marker.t]


@pytest.mark.parametrize("bad", [[[(0.3, (0.0, 0.1))]], [[Push(-0.1, (0.0, 0.1))]]])
def test_cycle_pushes_must_be_pushes_timed_within_their_cycle(gait_robot, gait_plan, bad):
    with pytest.raises(StateError, match=r"cycle_pushes=.*timed from the cycle's start"):
        run_gait(gait_robot, gait_plan, 1, cycle_pushes=bad)


def test_a_campaign_trial_applies_each_push_in_its_planned_cycle(gait_robot, gait_plan):
    """The campaign's pushes are drawn on the planned timeline; each acts in its phase of the
    actual cycle it was drawn for (two null pushes in cycle 0, one in cycle 1)."""
    period = sum(gait_plan.durations.values())
    pushes = ((0.3, 0.0, 0.0, "B"), (0.5, 0.0, 0.0, "B"), (period + 0.3, 0.0, 0.0, "B"))
    spec = TrialSpec("push", seed=7, cycles=2, size=0.0, pushes=pushes)
    result = run_trial_gait(spec, gait_plan, gait_robot, None)
    assert result.ended == "cycles"
    start = result.cycles[1].t_start
    assert [p.t for p in result.trajectory.events_of("push")] == [0.3, 0.5, start + 0.3]
