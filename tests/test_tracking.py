"""The tracking controllers' tick (pinhop.control.tracking) against their numpy definitions:
the float-table interpolation of ``PhaseTracker.torque`` against ``reference`` (x_ref, u_ref,
K interpolated on the grid), and ``RestBalance.torque`` against tau_hold - K (x - x_eq)."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.gait import GaitController


@pytest.fixture(scope="module")
def controller(gait_robot, gait_plan):
    return GaitController(gait_robot, gait_plan)


@pytest.mark.parametrize("name", ["B", "F", "A"])
def test_phase_tracker_torque_is_its_reference_law(controller, name):
    tracker = controller.trackers[name]
    rng = np.random.default_rng(7)
    # inside the phase, on grid points, and beyond both ends (held)
    times = [*rng.uniform(0.0, tracker.duration, 200), *tracker.times[::7], -0.1, 1e3]
    for s in times:
        x = tracker.reference(s)[0] + rng.normal(scale=0.05, size=4)
        x_ref, u_ref, gain = tracker.reference(s)
        expected = u_ref - float(gain @ (x - x_ref))
        assert tracker.torque(s, x.tolist()) == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_rest_balance_torque_is_its_law(controller):
    rest = controller.rest
    rng = np.random.default_rng(8)
    for _ in range(100):
        x = rest.x_eq + rng.normal(scale=0.05, size=4)
        expected = rest.tau_hold - float(rest.gain @ (x - rest.x_eq))
        assert rest.torque(tuple(x.tolist())) == pytest.approx(expected, rel=1e-12, abs=1e-12)
