"""Phase A after the touchdown: re-planned from a post-impact state off the plan, the nominal
phase A kept near it (:data:`pinhop.gait.REPLAN_THRESHOLD`), and re-planned with a relaxed
clearance where none exists with the plan's (a landing spot 2 cm below the take-off)."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.gait import GaitController, replanning, run_gait
from pinhop.gait.tuning import PHASE_A_MARGINS, QP_FRICTION, REPLAN_THRESHOLD, SETTLED
from pinhop.sim.trajectory import Event
from pinhop.world import Ground, World


@pytest.mark.parametrize(("offset", "replanned"), [(0.5, False), (3.0, True)])
def test_phase_a_replanned_only_off_the_plan(gait_robot, gait_plan, offset, replanned):
    """A post-impact state offset [threshold units] from the nominal phase A's start: within
    the threshold the nominal phase A is tracked, beyond it a re-planned one that starts at
    the measured state."""
    controller = GaitController(gait_robot, gait_plan)
    controller.start_cycle(0.0)
    nominal = controller.trackers["A"]
    start = nominal.x_ref[0]
    x = start + offset * np.array([*[REPLAN_THRESHOLD[0]] * 2, *[REPLAN_THRESHOLD[1]] * 2])
    q = np.array([gait_plan.command.step, 0.0, x[0], x[1]])
    v_plus = np.array([0.0, 0.0, x[2], x[3]])
    t = gait_plan.durations["B"] + gait_plan.durations["F"]
    controller.on_event(Event("touchdown", t, q, np.zeros(4), {"v_plus": v_plus}))
    tracker = controller.trackers["A"]
    assert (tracker is not nominal) == replanned
    assert np.allclose(tracker.x_ref[0], x if replanned else start, atol=1e-9)
    assert not controller.misses


STEP_DOWN = 0.02  # [m] the landing spot below the take-off ground (the campaign's largest)


def _step_down_run(robot, plan):
    world = World(mu=1.0, ground=Ground.steps([(0.5 * plan.command.step, -STEP_DOWN)]))
    return run_gait(robot, plan, 1, world=world)


def test_step_down_touchdown_relaxes_the_clearance(gait_robot, gait_plan):
    """A 2 cm step down lands 2.6 deg late in theta1, from where no phase A keeps the plan's
    2 cm clearance: phase A is re-planned with the clearance relaxed (a miss) and the cycle
    ends at rest at x_eq with lam_z >= lam_min, inside the QP's cone, every point above the
    ground, in at most twice the planned cycle time (the campaign's rule)."""
    result = _step_down_run(gait_robot, gait_plan)
    assert result.ended == "cycles"
    [cycle] = result.cycles
    assert cycle.outcome == "ok"
    assert cycle.touchdown_error[0] > 2.0  # [deg] the late touchdown the test is about
    misses = [m["what"] for m in cycle.misses]
    assert any(m.startswith("phase A re-planned with clearance") for m in misses), misses
    assert not any("re-plan failed" in m for m in misses)
    assert cycle.lambda_z_min >= 0.05 * gait_robot.weight - 1e-9
    assert cycle.friction_ratio_max <= QP_FRICTION * 1.0 + 1e-9
    t = np.arange(cycle.t_touchdown, result.trajectory.t_end, 1e-3)
    q, v = result.trajectory.sample(t)
    ground = result.world.ground
    heights = [z - ground.height(x) for qk in q for x, z in gait_robot.points(qk)[1:]]
    assert min(heights) > 0.0  # elbow and tip above the ground under them
    x_end = np.array([q[-1, 2], q[-1, 3], v[-1, 2], v[-1, 3]])
    x_eq = np.concatenate([gait_plan.theta_eq, np.zeros(2)])
    assert np.all(np.abs(x_end - x_eq)[:2] <= SETTLED[0])
    assert np.all(np.abs(x_end - x_eq)[2:] <= SETTLED[1])
    assert cycle.t_end - cycle.t_start <= 2.0 * sum(gait_plan.durations.values())


def test_step_down_without_the_relaxation_fails(gait_robot, gait_plan, monkeypatch):
    """The control of the test above: with the plan's clearance only, the same touchdown
    ends the run in a physical failure within 0.2 s of the touchdown."""
    kept = tuple(m for m in PHASE_A_MARGINS if m[1] is None)
    monkeypatch.setattr(replanning, "PHASE_A_MARGINS", kept)
    result = _step_down_run(gait_robot, gait_plan)
    assert result.ended in ("slip", "fall")
    [cycle] = result.cycles
    assert result.trajectory.t_end - cycle.t_touchdown < 0.2
