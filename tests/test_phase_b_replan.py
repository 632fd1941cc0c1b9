"""The rest of phase B re-planned from a pushed stance state (pinhop.plan.replan, issue 11's
pushes), held to Pinocchio: the re-plan starts at the measured state, its stance keeps
lam_z >= lam_min and the cone on Pinocchio's lam, it integrates under Pinocchio's pinned
dynamics to the release state, where the plan's torque step releases the foot; in the closed
loop a push that slipped the foot at the release before now lifts off as planned and the
cycle goes on, and a failed re-plan is a miss, not an exception."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pinhop.contact import stance_dynamics
from pinhop.gait import _PUSHED_B_SHIFT, run_gait
from pinhop.plan.replan import PhaseBReplanner, TailReplanner
from pinhop.push import Push, push_response
from pinhop.world import World

# a push held by the foot in phase B (the campaign's seed 17505759936366358979, phase B): the
# tracked phase B let theta1 drift 0.008 -> 0.117 rad by the release, and the foot slipped
PUSH = Push(0.620, (-0.326, -0.249))


def _pinned(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.array([0.0, 0.0, x[0], x[1]]), np.array([0.0, 0.0, x[2], x[3]])


@pytest.fixture(scope="module")
def pushed(gait_robot, gait_plan):
    """(x after the push, the rest of phase B left [s], the re-planned plan)."""
    x = gait_plan.state(gait_robot, "B", PUSH.t)
    q, v = _pinned(x)
    response = push_response(gait_robot, q, v, np.array(PUSH.impulse), "stance", 1.0)
    assert not response.released
    x_start = np.concatenate([x[:2], response.v_plus[2:]])
    left = gait_plan.durations["B"] - PUSH.t
    replanner = PhaseBReplanner(gait_robot, gait_plan)
    plan = replanner.replan(x_start, left, left + _PUSHED_B_SHIFT, gait_plan, PUSH.t)
    assert plan is not None, replanner.last.status
    return x_start, left, plan


def test_replan_starts_at_the_measured_state_and_ends_at_the_release_state(gait_plan, pushed):
    x_start, left, plan = pushed
    np.testing.assert_allclose(plan.knots["B"][:, 0], x_start, atol=1e-9)
    np.testing.assert_allclose(plan.knots["B"][:, -1], gait_plan.knots["B"][:, -1], atol=1e-9)
    assert left - 1e-6 <= plan.durations["B"] <= left + _PUSHED_B_SHIFT + 1e-6
    for name in ("F", "A"):  # the rest of the cycle is the plan's
        assert np.array_equal(plan.knots[name], gait_plan.knots[name])


def test_replanned_stance_keeps_the_contact_on_pinocchios_lam(gait_robot, gait_plan, pushed):
    """At the collocation points the planning bounds (lam_min + margin, 0.8 mu) to IPOPT's
    tolerance; on the interpolant (32 points per interval) within test_plan's tolerances of
    the nominal plan (5 % of lam_min; the physical cone)."""
    _, _, plan = pushed
    settings, mu = gait_plan.settings, gait_plan.command.mu
    lam_min = gait_plan.lambda_min(gait_robot)
    edges = plan.interval_edges("B")
    middles = (edges[:-1] + edges[1:]) / 2
    fill = np.linspace(0.0, 1.0, 32, endpoint=False)
    dense = np.append((edges[:-1, None] + np.diff(edges)[:, None] * fill).ravel(), edges[-1])
    for times, floor, cone in (
        (np.sort(np.concatenate([edges, middles])), -1e-6, settings.friction_margin * mu),
        (dense, -0.05 * lam_min - settings.normal_force_margin, mu),
    ):
        x, u = plan.state(gait_robot, "B", times), plan.torque("B", times)
        lam = np.array(
            [
                stance_dynamics(gait_robot, *_pinned(xk), float(uk)).lam
                for xk, uk in zip(x, u, strict=True)
            ]
        )
        assert lam[:, 1].min() - lam_min - settings.normal_force_margin >= floor
        assert np.all(np.abs(lam[:, 0]) <= cone * lam[:, 1] + 1e-6)


def test_replanned_phase_b_is_a_motion_of_pinocchios_pinned_robot(gait_robot, pushed):
    """Pinocchio's pinned dynamics under the re-planned torque, integrated from the measured
    state, reach the release state (the collocation's error, open loop over the unstable
    stance: within 1e-3 rad and 1e-2 rad/s; here 5e-4 and 6e-3)."""
    x_start, _, plan = pushed

    def f(t: float, x: np.ndarray) -> np.ndarray:
        a = stance_dynamics(gait_robot, *_pinned(x), float(plan.torque("B", t))).a
        return np.concatenate([x[2:], a[2:]])

    end = solve_ivp(f, (0.0, plan.durations["B"]), x_start, rtol=1e-10, atol=1e-10).y[:, -1]
    off = end - plan.knots["B"][:, -1]
    assert np.all(np.abs(off[:2]) <= 1e-3) and np.all(np.abs(off[2:]) <= 1e-2), off


def test_the_torque_step_at_the_replanned_release_releases(gait_robot, gait_plan, pushed):
    """Both release conditions (pinhop.plan.junctions.torque_release) on Pinocchio: the
    pinned contact would have to pull, and the free foot accelerates upward."""
    _, _, plan = pushed
    q, v = _pinned(plan.knots["B"][:, -1])
    tau = float(plan.torques["F"][0])
    settings = gait_plan.settings
    assert stance_dynamics(gait_robot, q, v, tau).lam[1] <= settings.release_normal_force + 1e-6
    foot_z = gait_robot.flight_acceleration(q, v, tau)[1]
    assert foot_z >= settings.release_foot_acceleration - 1e-6


def test_a_pushed_phase_b_lifts_off_as_planned_and_the_cycle_goes_on(gait_robot, gait_plan):
    """Tolerances: the lift-off within a control tick (1 ms) of the re-planned torque step,
    its direction within 0.1 deg and L within 0.1 % of the plan's, the touchdown posture
    within 0.1 deg, the advance within 2 mm of the step (the nominal gait's: 0.04 deg,
    0.02 %, 0.06 deg, 0.7 mm)."""
    mu = gait_plan.command.mu
    result = run_gait(gait_robot, gait_plan, 2, world=World(mu=mu), cycle_pushes=[[PUSH]])
    assert result.ended == "cycles"
    first = result.cycles[0]
    [replan] = first.misses
    assert replan["t"] == PUSH.t and replan["what"].startswith("phase B re-planned")
    [release] = [t for t, mode in result.modes if mode == "release"][:1]
    assert gait_plan.durations["B"] <= release <= gait_plan.durations["B"] + _PUSHED_B_SHIFT
    assert 0.0 <= first.t_liftoff - release <= 1e-3
    lam_min = gait_plan.lambda_min(gait_robot)
    for cycle in result.cycles:
        assert cycle.outcome == "ok"
        assert abs(cycle.liftoff_direction_error) <= 0.1
        assert abs(cycle.momentum_error_relative) <= 1e-3
        assert max(abs(e) for e in cycle.touchdown_error) <= 0.1
        assert cycle.advance == pytest.approx(gait_plan.command.step, abs=2e-3)
        assert cycle.lambda_z_min >= lam_min and cycle.friction_ratio_max <= mu


def test_a_failed_replan_is_a_miss_and_the_tracked_phase_b_goes_on(
    gait_robot, gait_plan, monkeypatch
):
    """The negative control: without a re-plan the same push slips the foot at the release
    (a physical end of the run, its log kept), and the controller raised nothing."""
    for replanner in (PhaseBReplanner, TailReplanner):
        monkeypatch.setattr(replanner, "replan", lambda self, *args, **kwargs: None)
    result = run_gait(gait_robot, gait_plan, 2, world=World(mu=1.0), cycle_pushes=[[PUSH]])
    assert result.ended == "slip" and len(result.cycles) == 1
    assert result.trajectory.events[-1].kind == "slip"
    [miss] = result.cycles[0].misses
    assert (miss["t"], miss["mode"]) == (PUSH.t, "B")
    assert miss["what"] == "phase B re-plan failed; the tracked phase B goes on"
