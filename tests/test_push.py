"""Pushes at the CoM (issue 11, category b) against momentum balances.

In flight a push P changes the linear momentum by P and the angular momentum about the CoM not
at all; in stance the contact impulse Lambda at the foot adds to the linear momentum change
(P + Lambda) but has no moment about the foot, so the angular momentum about the foot changes
by the moment of P alone. Each holds in both simulator modes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop import Push, World, load_acrobot
from pinhop.errors import StateError
from pinhop.sim.simulate import simulate

MODES = {"continuous": {}, "sampled": {"rate": 1000.0}}


class Passive:
    def __init__(self) -> None:
        self.seen: list[tuple[float, np.ndarray]] = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        self.seen.append((t, v.copy()))
        return 0.0


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def _momenta(robot, q, v):
    return (
        robot.total_mass * robot.com_velocity(q, v),
        robot.angular_momentum(q, v),
        robot.angular_momentum_about_foot(q, v),
    )


def _cross(r: np.ndarray, p: np.ndarray) -> float:
    return float(r[0] * p[1] - r[1] * p[0])


@pytest.mark.parametrize("mode", MODES)
def test_push_in_flight_changes_linear_momentum_by_the_impulse(robot, mode):
    q0, v0 = np.array([0.0, 2.0, 1.0, 0.5]), np.array([1.0, 1.0, 2.0, -1.0])
    push = Push(0.1005, (0.3, -0.4))
    traj = simulate(robot, Passive(), q0, v0, 0.3, "flight", **MODES[mode], pushes=[push])
    assert [e.kind for e in traj.events] == ["push"]
    event = traj.events[0]
    assert event.t == push.t and not event.info["released"]
    assert np.all(event.info["contact_impulse"] == 0.0)
    v_plus = event.info["v_plus"]
    p0, l0, _ = _momenta(robot, event.q, event.v)
    p1, l1, _ = _momenta(robot, event.q, v_plus)
    assert np.abs(p1 - p0 - np.array(push.impulse)).max() < 1e-12
    assert abs(l1 - l0) < 1e-12
    # the CoM then flies the parabola of its new velocity
    c0, vc = robot.com(event.q), robot.com_velocity(event.q, v_plus)
    for t in (0.15, 0.25):
        q, _ = traj.sample(t)
        s = t - push.t
        assert (
            np.abs(robot.com(q) - (c0 + vc * s + 0.5 * np.array([0.0, -robot.g]) * s**2)).max()
            < 1e-9
        )


@pytest.mark.parametrize("mode", MODES)
def test_push_in_stance_is_answered_by_the_contact_impulse(robot, mode):
    q0 = np.array([0.0, 0.0, math.pi / 2 - 0.05, 0.1])
    push = Push(0.05, (0.25, -0.3))
    traj = simulate(robot, Passive(), q0, np.zeros(4), 0.2, **MODES[mode], pushes=[push])
    assert [e.kind for e in traj.events] == ["push"]
    event = traj.events[0]
    contact, v_plus = event.info["contact_impulse"], event.info["v_plus"]
    assert not event.info["released"] and contact[1] > 0 and abs(contact[0]) <= contact[1]
    assert np.abs(v_plus[:2]).max() < 1e-12  # the foot stays at rest
    p0, _, lo0 = _momenta(robot, event.q, event.v)
    p1, _, lo1 = _momenta(robot, event.q, v_plus)
    assert np.abs(p1 - p0 - (np.array(push.impulse) + contact)).max() < 1e-12
    r = robot.com(event.q) - robot.foot_position(event.q)
    assert abs(lo1 - lo0 - _cross(r, np.array(push.impulse))) < 1e-12
    after = traj.t > push.t
    assert np.all(traj.phase[after] == "stance") and np.all(traj.q[after, :2] == 0.0)


@pytest.mark.parametrize("mode", MODES)
def test_upward_push_releases_the_foot(robot, mode):
    """A 4 N s upward push on the standing robot would need the ground to pull: the foot is
    released, with the free impulse (Lambda = 0), and the robot flies."""
    q0 = np.array([0.0, 0.0, math.pi / 2 - 0.05, 0.1])
    push = Push(0.05, (0.0, 4.0))
    traj = simulate(robot, Passive(), q0, np.zeros(4), 0.2, **MODES[mode], pushes=[push])
    event = traj.events[0]
    assert event.kind == "push" and event.info["released"]
    assert np.all(event.info["contact_impulse"] == 0.0)
    v_plus = event.info["v_plus"]
    assert v_plus[1] > 0  # the free foot moves up
    p0, l0, _ = _momenta(robot, event.q, event.v)
    p1, l1, _ = _momenta(robot, event.q, v_plus)
    assert np.abs(p1 - p0 - np.array(push.impulse)).max() < 1e-12
    assert abs(l1 - l0) < 1e-12
    after = traj.t > push.t
    assert traj.phase[after][0] == "flight" and traj.q[after, 1].max() > 0.05


@pytest.mark.parametrize("mode", MODES)
def test_push_whose_contact_impulse_leaves_the_cone_is_a_slip(robot, mode):
    q0 = np.array([0.0, 0.0, math.pi / 2 - 0.05, 0.1])
    push = Push(0.05, (3.0, -1.0))  # |Lambda_x| / Lambda_z = 0.47 on the pinned foot
    world = World(mu=0.3)
    traj = simulate(
        robot, Passive(), q0, np.zeros(4), 0.2, world=world, **MODES[mode], pushes=[push]
    )
    assert [e.kind for e in traj.events] == ["slip"]
    slip = traj.events[0]
    contact = slip.info["contact_impulse"]
    assert slip.info["at"] == "push" and slip.t == push.t and slip.info["mu"] == 0.3
    assert contact[1] > 0 and 0.46 < abs(contact[0]) / contact[1] < 0.47
    assert traj.t_end == push.t
    ideal = simulate(
        robot, Passive(), q0, np.zeros(4), 0.1, world=World(mu=math.inf), pushes=[push]
    )
    assert ideal.events[0].kind == "push"


def test_push_on_a_tick_comes_before_the_controller_call(robot):
    controller = Passive()
    q0, v0 = np.array([0.0, 2.0, 1.0, 0.5]), np.array([1.0, 1.0, 2.0, -1.0])
    push = Push(0.1, (0.3, -0.4))
    traj = simulate(robot, controller, q0, v0, 0.2, "flight", rate=1000.0, pushes=[push])
    ((_, v_seen),) = [(t, v) for t, v in controller.seen if abs(t - 0.1) < 1e-12]
    assert np.array_equal(v_seen, traj.events[0].info["v_plus"])
    assert len(controller.seen) == 200  # once per tick, the push adds no call


def test_pushes_outside_the_run_are_ignored_and_bad_pushes_raise(robot):
    q0, v0 = np.array([0.0, 2.0, 1.0, 0.5]), np.zeros(4)
    pushes = [Push(-1.0, (1.0, 0.0)), Push(0.5, (1.0, 0.0))]
    assert simulate(robot, Passive(), q0, v0, 0.1, "flight", pushes=pushes).events == []
    with pytest.raises(StateError, match=r"impulse=\(1\.0,\).*two finite components"):
        Push(0.1, (1.0,))
    with pytest.raises(StateError, match="t=nan"):
        Push(math.nan, (1.0, 0.0))
    with pytest.raises(StateError, match="expected a time"):
        Push(0.1, "ab")
    with pytest.raises(StateError, match=r"expected a sequence of pinhop\.push\.Push"):
        simulate(robot, Passive(), q0, v0, 0.1, "flight", pushes=[(0.1, (1.0, 0.0))])
