"""Phase A after the touchdown: re-planned from a post-impact state off the plan, the nominal
phase A kept near it (:data:`pinhop.gait.REPLAN_THRESHOLD`)."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.gait import REPLAN_THRESHOLD, GaitController
from pinhop.simulate import Event


@pytest.mark.parametrize(("offset", "replanned"), [(0.5, False), (3.0, True)])
def test_phase_a_replanned_only_off_the_plan(gait_robot, gait_plan, offset, replanned):
    """A post-impact state offset [threshold units] from the nominal phase A's start: within
    the threshold the nominal phase A is tracked, beyond it a re-planned one that starts at
    the measured state."""
    controller = GaitController(gait_robot, gait_plan)
    controller.start_cycle(0.0)
    start = controller.trackers["A"].x_ref[0]
    x = start + offset * np.array([*[REPLAN_THRESHOLD[0]] * 2, *[REPLAN_THRESHOLD[1]] * 2])
    q = np.array([gait_plan.command.step, 0.0, x[0], x[1]])
    v_plus = np.array([0.0, 0.0, x[2], x[3]])
    t = gait_plan.durations["B"] + gait_plan.durations["F"]
    controller.on_event(Event("touchdown", t, q, np.zeros(4), {"v_plus": v_plus}))
    tracker = controller.trackers["A"]
    assert (tracker is not controller._nominal_a) == replanned
    assert np.allclose(tracker.x_ref[0], x if replanned else start, atol=1e-9)
    assert not controller.misses
