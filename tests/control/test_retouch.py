"""The elbow in an unplanned flight (pinhop.control.retouch): the re-touchdown predicted on the
model against Pinocchio's simulated one, and a released push whose re-touchdown slipped under
the plain elbow hold now landing inside the cone and completing its cycles.

The push is the campaign's: the phase-B push of push seed 17 of ``category_seeds(0, 40)``
(0.232 N s at 20 deg, 0.135 s into phase B); it releases the foot, and under the hold the foot
comes back 9.1 ms later with |Lambda_x| / Lambda_z = 1.14 > mu = 1 (a slip)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop.campaign.disturbances import sample_trial
from pinhop.control.retouch import ElbowLaw, RetouchChooser, RetouchPredictor, cone_margin
from pinhop.errors import StateError
from pinhop.gait import GaitResult, run_gait
from pinhop.push import Push
from pinhop.sim.simulate import simulate

SEED = 15123668868933100198  # category_seeds(0, 40)["push"][17]


class _Constant:
    """A controller holding one torque [N m]."""

    def __init__(self, tau: float) -> None:
        self.tau = tau

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return self.tau


def _pushed(robot, plan) -> tuple[GaitResult, Push]:
    t, p_x, p_z, phase = sample_trial("push", SEED, 3, plan, robot.params).pushes[0]
    assert phase == "B"
    push = Push(t, (p_x, p_z))
    return run_gait(robot, plan, 2, cycle_pushes=[[push]]), push


@pytest.fixture(scope="module")
def pushed(gait_robot, gait_plan):
    return _pushed(gait_robot, gait_plan)


def _retouch(result: GaitResult, push: Push):
    """The push's event and the event after it (the unplanned flight's end)."""
    events = result.trajectory.events
    [k] = [i for i, e in enumerate(events) if e.kind in ("push", "slip") and e.t == push.t]
    return events[k], events[k + 1]


@pytest.mark.parametrize("tau", [-80.0, -20.0, 0.0, 40.0])
def test_the_predicted_retouchdown_is_pinocchios(gait_robot, gait_plan, pushed, tau):
    """From the unplanned flight's state 2 ms after the push, under a constant torque: the
    foot's touchdown time within 1 us and its impulse within 5e-5 N s of Pinocchio's simulated
    one (rtol 1e-12); a fall (the tip first) at its time within one RK4 step."""
    result, push = pushed
    t0 = push.t + 2e-3
    qs, vs = result.trajectory.sample(np.array([t0]))
    q, v = qs[0], vs[0]
    predictor = RetouchPredictor(gait_robot, gait_plan.command.mu)
    predicted = predictor.predict(q, v, ElbowLaw(0.0, 0.0, 0.0, tau, math.inf), 0.0)
    assert predicted is not None
    run = simulate(
        gait_robot,
        _Constant(tau),
        q,
        v,
        t0 + 0.5,
        "flight",
        t0=t0,
        rtol=1e-12,
        atol=1e-12,
        stop_after=("touchdown",),
    )
    [event] = [e for e in run.events if e.kind != "liftoff"]
    if event.kind == "fall":
        assert predicted.point == event.info["point"] and predicted.margin == -math.inf
        assert abs(predicted.dt - (event.t - t0)) <= predictor.step
        return
    assert predicted.point == "foot"
    assert predicted.dt == pytest.approx(event.t - t0, abs=1e-6)
    np.testing.assert_allclose(predicted.impulse, event.info["impulse"], atol=5e-5)
    np.testing.assert_allclose(predicted.v_minus, event.v, atol=1e-4)
    inside = not (event.info["impulse_pulls"] or event.info["impulse_outside_cone"])
    assert (predicted.margin >= 0) == inside


def test_a_released_push_now_retouches_inside_the_cone_and_completes_its_cycles(gait_plan, pushed):
    result, push = pushed
    released, landing = _retouch(result, push)
    assert released.kind == "push" and released.info["released"]
    assert landing.kind == "touchdown"
    lam_x, lam_z = landing.info["impulse"]
    assert lam_z > 0 and abs(lam_x) <= gait_plan.command.mu * lam_z
    assert result.ended == "cycles" and [c.outcome for c in result.cycles] == ["ok", "ok"]
    assert result.cycles[0].advance >= 0.5 * gait_plan.command.step


def test_control_under_the_plain_hold_the_same_push_slips_at_the_retouchdown(
    gait_robot, gait_plan, monkeypatch
):
    monkeypatch.setattr(
        RetouchChooser,
        "torque",
        lambda self, q, v, angle, rate, ground: self.hold(q, v, angle, rate),
    )
    result, push = _pushed(gait_robot, gait_plan)
    _, landing = _retouch(result, push)
    assert landing.kind == "slip" and landing.info["at"] == "touchdown"
    lam_x, lam_z = landing.info["impulse"]
    assert abs(lam_x) > gait_plan.command.mu * lam_z > 0
    assert result.ended == "slip"


@pytest.mark.parametrize("theta2", [-2.0, 0.0, 0.48, 1.7])
def test_the_elbows_effective_inertia_is_pinocchios(gait_robot, theta2):
    """1 / (M^-1)_22 of Pinocchio's full mass matrix (the CoM free) equals det M_f / M_f11 of
    the reduced flight dynamics, at any base position and theta1."""
    predictor = RetouchPredictor(gait_robot, 1.0)
    q = np.array([0.3, 0.2, 1.1, theta2])
    expected = 1.0 / np.linalg.inv(gait_robot.mass_matrix(q))[3, 3]
    assert predictor.inertia(theta2) == pytest.approx(expected, rel=1e-12)


def test_cone_margin():
    assert cone_margin(np.array([0.0, 2.0]), 0.5) == pytest.approx(0.5)
    assert cone_margin(np.array([-3.0, 4.0]), 1.0) == pytest.approx(0.2)
    assert cone_margin(np.array([3.0, 1.0]), 1.0) < 0
    assert cone_margin(np.array([0.0, -1.0]), 1.0) == pytest.approx(-1.0)


@pytest.mark.parametrize(
    ("mu", "step", "horizon"), [(0.0, 5e-4, 0.3), (1.0, 0.0, 0.3), (1.0, 0.5, 0.3)]
)
def test_bad_predictor_settings_raise(gait_robot, mu, step, horizon):
    with pytest.raises(StateError, match="expected"):
        RetouchPredictor(gait_robot, mu, step, horizon)
