"""The rest of phase B re-planned from a pushed stance state (pinhop.plan.replan, issue 11's
pushes), held to Pinocchio, for both re-plans: to the plan's release state
(PhaseBReplanner), and the tail with a free lift-off, the flight and phase A (TailReplanner,
for a push too late for the plan's release state). Each starts at the measured state, its
stance keeps lam_z >= lam_min and the cone on Pinocchio's lam, its phase B integrates under
Pinocchio's pinned dynamics to its release state, where the torque step to the flight's
first torque releases the foot; the tail's flight lands at the command's step and its phase
A starts from Pinocchio's impact map and ends at rest. In the closed loop pushes that slipped
the foot before now lift off as planned and the cycles go on, and failed re-plans are a miss,
not an exception."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pinhop.contact.laws import stance_dynamics, touchdown_impact
from pinhop.gait import run_gait
from pinhop.gait.tuning import PUSHED_B_SHIFT
from pinhop.plan.replan import LEAST_LEFT, PhaseBReplanner, TailReplanner
from pinhop.push import Push, push_response
from pinhop.world import World

# pushes held by the foot in phase B (the campaign's push seeds 17505759936366358979 and
# 13958262036582766139, phase B, rounded): the tracked phase B let theta1 drift (0.008 ->
# 0.117 rad by the release on the first), and the foot slipped at the release; the second
# comes too late for the plan's release state, and the tail re-plan answers it
PUSH = Push(0.6203, (-0.3262, -0.2493))
LATE_PUSH = Push(0.8584, (-0.2960, -0.1725))
REPLANS = {"to the release state": (PhaseBReplanner, PUSH), "tail": (TailReplanner, LATE_PUSH)}


def _pinned(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return np.array([0.0, 0.0, x[0], x[1]]), np.array([0.0, 0.0, x[2], x[3]])


def _replanned(kind: str, robot, plan):
    """(kind, x after the push, the bounds of phase B's rest [s], the re-planned plan)."""
    replanner, push = REPLANS[kind][0](robot, plan), REPLANS[kind][1]
    x = plan.state("B", push.t)
    q, v = _pinned(x)
    response = push_response(robot, q, v, np.array(push.impulse), "stance", 1.0)
    assert not response.released and not response.check.slips
    x_start = np.concatenate([x[:2], response.v_plus[2:]])
    left = plan.durations["B"] - push.t
    bounds = (max(left - PUSHED_B_SHIFT, LEAST_LEFT), left + PUSHED_B_SHIFT)
    latest = (plan.durations["A"],) if kind == "tail" else ()
    replanned = replanner.replan(x_start, *bounds, *latest, plan, push.t)
    assert replanned is not None, replanner.last.status
    return kind, x_start, bounds, replanned


@pytest.fixture(scope="module")
def replans(gait_robot, gait_plan):
    return {kind: _replanned(kind, gait_robot, gait_plan) for kind in REPLANS}


@pytest.fixture(params=list(REPLANS))
def pushed(request, replans):
    return replans[request.param]


def test_replan_starts_at_the_measured_state(gait_plan, pushed):
    kind, x_start, (shortest, longest), plan = pushed
    np.testing.assert_allclose(plan.knots["B"][:, 0], x_start, atol=1e-9)
    assert shortest - 1e-6 <= plan.durations["B"] <= longest + 1e-6
    if kind == "tail":
        return
    # to the plan's release state; the rest of the cycle is the plan's
    np.testing.assert_allclose(plan.knots["B"][:, -1], gait_plan.knots["B"][:, -1], atol=1e-9)
    for name in ("F", "A"):
        assert np.array_equal(plan.knots[name], gait_plan.knots[name])


def test_replanned_stance_keeps_the_contact_on_pinocchios_lam(gait_robot, gait_plan, pushed):
    """At the collocation points the planning bounds (lam_min + margin, 0.8 mu) to IPOPT's
    tolerance; on the interpolant (32 points per interval) within test_plan's tolerances of
    the nominal plan (5 % of lam_min; the physical cone)."""
    kind, _, _, plan = pushed
    settings, mu = gait_plan.settings, gait_plan.command.mu
    lam_min = gait_plan.lambda_min()
    for name in ("B", "A") if kind == "tail" else ("B",):
        edges = plan.interval_edges(name)
        middles = (edges[:-1] + edges[1:]) / 2
        fill = np.linspace(0.0, 1.0, 32, endpoint=False)
        dense = np.append((edges[:-1, None] + np.diff(edges)[:, None] * fill).ravel(), edges[-1])
        for times, floor, cone in (
            (np.sort(np.concatenate([edges, middles])), -1e-6, settings.friction_margin * mu),
            (dense, -0.05 * lam_min - settings.normal_force_margin, mu),
        ):
            x, u = plan.state(name, times), plan.torque(name, times)
            lam = np.array(
                [
                    stance_dynamics(gait_robot, *_pinned(xk), float(uk)).lam
                    for xk, uk in zip(x, u, strict=True)
                ]
            )
            assert lam[:, 1].min() - lam_min - settings.normal_force_margin >= floor, name
            assert np.all(np.abs(lam[:, 0]) <= cone * lam[:, 1] + 1e-6), name


def test_replanned_phase_b_is_a_motion_of_pinocchios_pinned_robot(gait_robot, pushed):
    """Pinocchio's pinned dynamics under the re-planned torque, integrated from the measured
    state, reach the re-plan's release state (the collocation's error, open loop over the
    unstable stance: within 1e-3 rad and 1e-2 rad/s; here at most 5e-4 and 6e-3)."""
    _, x_start, _, plan = pushed

    def f(t: float, x: np.ndarray) -> np.ndarray:
        a = stance_dynamics(gait_robot, *_pinned(x), float(plan.torque("B", t))).a
        return np.concatenate([x[2:], a[2:]])

    end = solve_ivp(f, (0.0, plan.durations["B"]), x_start, rtol=1e-10, atol=1e-10).y[:, -1]
    off = end - plan.knots["B"][:, -1]
    assert np.all(np.abs(off[:2]) <= 1e-3) and np.all(np.abs(off[2:]) <= 1e-2), off


def test_the_torque_step_at_the_replanned_release_releases(gait_robot, gait_plan, pushed):
    """Both release conditions (pinhop.plan.junctions.torque_release) on Pinocchio at the
    re-plan's lift-off state and flight torque: the pinned contact would have to pull, and
    the free foot accelerates upward."""
    _, _, _, plan = pushed
    q, v = _pinned(plan.knots["B"][:, -1])
    tau = float(plan.torques["F"][0])
    settings = gait_plan.settings
    assert stance_dynamics(gait_robot, q, v, tau).lam[1] <= settings.release_normal_force + 1e-6
    foot_z = gait_robot.flight_acceleration(q, v, tau)[1]
    assert foot_z >= settings.release_foot_acceleration - 1e-6


def test_the_tail_lands_at_the_step_and_phase_a_ends_at_rest(gait_robot, gait_plan, replans):
    """The tail's flight from its lift-off (the CoM on its parabola from the pinned foot,
    Pinocchio's CoM kinematics) puts the foot on the ground at the command's step; phase A
    starts from Pinocchio's impact map of the landing state, its impulse in the planning
    cone, and ends at rest at theta_eq; the landing posture within 2 deg of the plan's."""
    _, _, _, plan = replans["tail"]
    q_lo, v_lo = _pinned(plan.knots["B"][:, -1])
    c0 = gait_robot.com(q_lo) - gait_robot.foot_position(q_lo)
    vc0 = gait_robot.com_velocity(q_lo, v_lo)
    t_f, x_td = plan.durations["F"], plan.knots["F"][:, -1]
    np.testing.assert_allclose(plan.knots["F"][:, 0], plan.knots["B"][:, -1], atol=1e-9)
    q = np.array([0.0, 0.0, x_td[0], x_td[1]])
    com = c0 + vc0 * t_f + np.array([0.0, -0.5 * gait_robot.g * t_f**2])
    foot = com - (gait_robot.com(q) - gait_robot.foot_position(q))
    np.testing.assert_allclose(foot, [gait_plan.command.step, 0.0], atol=1e-7)
    v_base = (
        vc0 + np.array([0.0, -gait_robot.g * t_f]) - gait_robot.com_jacobian(q)[:, 2:] @ x_td[2:]
    )
    impact = touchdown_impact(gait_robot, q, np.concatenate([v_base, x_td[2:]]), mu=1.0)
    a = plan.knots["A"]
    np.testing.assert_allclose(a[:, 0], [*x_td[:2], *impact.v_plus[2:]], atol=1e-6)
    assert impact.check.normal_margin > 0.0
    assert impact.check.friction_ratio <= gait_plan.settings.friction_margin + 1e-6
    np.testing.assert_allclose(a[:, -1], [*gait_plan.theta_eq, 0.0, 0.0], atol=1e-9)
    assert plan.durations["A"] <= gait_plan.durations["A"] + 1e-6
    off = np.degrees(x_td[:2] - gait_plan.knots["F"][:2, -1])
    assert np.all(np.abs(off) <= 2.0 + 1e-6), off


@pytest.mark.parametrize("push", [PUSH, LATE_PUSH], ids=list(REPLANS))
def test_a_pushed_phase_b_lifts_off_cleanly_and_the_cycle_goes_on(gait_robot, gait_plan, push):
    """Tolerances: the lift-off within a control tick (1 ms) of the re-planned torque step;
    after the re-plan to the release state its direction within 0.1 deg and L within 0.1 % of
    the plan's (the tail's launch is its own: it is judged by its touchdown); the touchdown
    posture within 0.1 deg (0.6 deg after the tail, which trades the planned posture for a
    phase A to rest), the advance within 2 mm of the step; the next cycle as the nominal gait
    (its figures: 0.04 deg, 0.02 %, 0.06 deg, 0.7 mm)."""
    mu = gait_plan.command.mu
    result = run_gait(gait_robot, gait_plan, 2, world=World(mu=mu), cycle_pushes=[[push]])
    assert result.ended == "cycles"
    first = result.cycles[0]
    [replan] = first.misses
    tail = push is LATE_PUSH
    how = "with the flight and phase A" if tail else "to the planned lift-off"
    assert replan["t"] == push.t and replan["what"].startswith(f"phase B re-planned {how}")
    [release] = [t for t, mode in result.modes if mode == "release"][:1]
    assert abs(release - gait_plan.durations["B"]) <= PUSHED_B_SHIFT
    assert 0.0 <= first.t_liftoff - release <= 1e-3
    lam_min = gait_plan.lambda_min()
    for cycle in result.cycles:
        assert cycle.outcome == "ok"
        if not (tail and cycle is first):
            assert abs(cycle.liftoff_direction_error) <= 0.1
            assert abs(cycle.momentum_error_relative) <= 1e-3
        landing = 0.6 if tail and cycle is first else 0.1
        assert max(abs(e) for e in cycle.touchdown_error) <= landing
        assert cycle.advance == pytest.approx(gait_plan.command.step, abs=2e-3)
        assert cycle.lambda_z_min >= lam_min and cycle.friction_ratio_max <= mu


def test_failed_replans_are_a_miss_and_the_tracked_phase_b_goes_on(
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
