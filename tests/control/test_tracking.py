"""The tracking controllers' tick (pinhop.control.tracking) against their numpy definitions:
the float-table interpolation of ``PhaseTracker.torque`` against ``reference`` (x_ref, u_ref,
K interpolated on the grid), and ``RestBalance.torque`` against tau_hold - K (x - x_eq)."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop.control import tracking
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


def _rk4(f, x, u, dt):
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize("name", ["B", "F"])
def test_tables_are_the_riccati_recursion_and_the_models_rollout(controller, name):
    """The scanned CasADi tables against a plain numpy construction: the reference is the
    model's RK4 response to u_ref over each grid step, and the gains are the backward Riccati
    recursion (one division per step) on the linearisation along it, ending in the rest's,
    the flight's or the terminal weight (start_cost is its value at the start)."""
    tracker = controller.trackers[name]
    kind = "flight" if name == "F" else "stance"
    symbolic = controller.tracking.symbolic
    lin = tracking.linearisation(symbolic, kind)

    def f(x, u):
        th, dth = x[:2], x[2:]
        acc = symbolic.stance(th, dth, u)[0] if kind == "stance" else symbolic.flight(th, dth, u)
        return np.concatenate([dth, np.asarray(acc).ravel()])

    x_ref, u_ref, dt = tracker.x_ref, tracker.u_ref, tracker.dt
    assert x_ref.shape[0] > 2 * tracking.SCAN_BLOCK  # the blocks' seams are crossed
    for k in range(0, x_ref.shape[0] - 1, 37):
        step = _rk4(f, x_ref[k], u_ref[k], dt)
        np.testing.assert_allclose(x_ref[k + 1], step, rtol=0, atol=1e-12)
    weights = controller.tracking.weights[name]
    q, r = weights.state(), weights.torque
    p = weights.state(weights.terminal)
    gains = np.zeros_like(tracker.gains)
    for k in range(x_ref.shape[0] - 1, -1, -1):
        a, b = (np.asarray(m) for m in lin(x_ref[k], u_ref[k]))
        ad = np.eye(4) + a * dt + a @ a * dt**2 / 2
        bd = b * dt + a @ b * dt**2 / 2
        gain = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
        p = q + ad.T @ p @ (ad - bd @ gain)
        p = 0.5 * (p + p.T)
        gains[k] = gain[0]
    np.testing.assert_allclose(tracker.gains, gains, rtol=1e-10, atol=1e-10 * np.abs(gains).max())
    np.testing.assert_allclose(tracker.start_cost, p, rtol=1e-10, atol=1e-10 * np.abs(p).max())
