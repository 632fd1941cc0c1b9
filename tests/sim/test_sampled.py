"""Sampled-data simulation (issue 12): the fixed-step Dormand-Prince 5 against DOP853 on the
same held torques.

The reference integrates each tick interval with DOP853 at rtol = atol = 1e-12 (the
continuous-time mode of ``simulate`` with the tick's torque held constant), chained tick by
tick with the torque the controller gives at each tick from the reference's own state; events
inside a tick are the continuous mode's, root-found on its dense output."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop import World, load_acrobot
from pinhop.errors import SimulationError, StateError
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Trajectory

RATE = 1000.0


class Feedback:
    """A smooth state feedback with a time-varying part, recording the times it is asked at:
    in stance a push-off torque, in flight a PD on theta2."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        self.times.append(t)
        if phase == "stance":
            return -60.0 + 3.0 * math.sin(40.0 * t) - 0.5 * v[3]
        return -30.0 * (q[3] - 1.0) - 2.0 * v[3]


class Swing:
    """A smooth state feedback on theta2 with a time-varying part."""

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return -8.0 * (q[3] - 0.6) - 0.8 * v[3] + 3.0 * math.sin(5.0 * t)


class Recording(Swing):
    def __init__(self) -> None:
        self.times: list[float] = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        self.times.append(t)
        return super().torque(t, q, v, phase)


class Held:
    def __init__(self, tau: float) -> None:
        self.tau = tau

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return self.tau


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def _reference(robot, controller, q, v, phase, t_end, world):
    """DOP853 (rtol 1e-12) tick by tick on the torque the controller gives at each tick."""
    parts, k = [], 0
    while k / RATE < t_end - 1e-12:
        t0, t1 = k / RATE, min((k + 1) / RATE, t_end)
        tau = controller.torque(t0, q, v, phase)
        part = simulate(
            robot, Held(tau), q, v, t1, phase, world=world, t0=t0, rtol=1e-12, atol=1e-12
        )
        parts.append(part)
        phase, q, v = part.final
        if part.events and part.events[-1].kind not in ("touchdown", "liftoff"):
            break
        k += 1
    return Trajectory.concatenate(parts)


SCENARIOS = {
    # flight -> touchdown -> stance -> slip (mu = 1)
    "flight_touchdown_stance": (
        Swing, "flight", (0.0, 0.4, 1.9, 0.4), (0.3, 0.5, -0.5, 0.2), 2.0, World(),
        ["touchdown", "slip"],
    ),
    # stance -> lift-off by lam_z -> 0 inside a tick -> flight -> touchdown -> stance -> fall
    # (the ideal contact: lam_x != 0 at that lift-off)
    "stance_liftoff_flight": (
        Feedback, "stance", (0.0, 0.0, math.pi / 2, 0.3), (0.0,) * 4, 0.5, World(mu=math.inf),
        ["liftoff", "touchdown", "fall"],
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", SCENARIOS)
def test_fixed_step_matches_dop853_on_the_same_held_torques(robot, name):
    make, phase, q0, v0, t_end, world, kinds = SCENARIOS[name]
    q0, v0 = np.array(q0), np.array(v0)
    fast = simulate(robot, make(), q0, v0, t_end, phase, world=world, rate=RATE)
    ref = _reference(robot, make(), q0, v0, phase, t_end, world)
    assert [e.kind for e in fast.events] == [e.kind for e in ref.events] == kinds
    errors = [abs(a.t - b.t) for a, b in zip(fast.events, ref.events, strict=True)]
    for a, b in zip(fast.events, ref.events, strict=True):
        assert np.abs(np.concatenate([a.q - b.q, a.v - b.v])).max() < 1e-8
    ticks = np.arange(round(t_end * RATE)) / RATE
    ticks = ticks[ticks <= min(fast.t_end, ref.t_end)]
    (qf, vf), (qr, vr) = fast.sample(ticks), ref.sample(ticks)
    error = max(np.abs(qf - qr).max(), np.abs(vf - vr).max())
    print(f"\n{name}: events {kinds}, time errors {errors}, state error {error:.1e} at ticks")
    assert max(errors) < 1e-9
    assert error < 1e-8
    # between the ticks the dense output is the cubic Hermite of each step: O(h^4)
    mids = ticks[:-1] + 0.5 / RATE
    (qf, vf), (qr, vr) = fast.sample(mids), ref.sample(mids)
    dq, dv = np.abs(qf - qr).max(), np.abs(vf - vr).max()
    print(f"dense output at mid-tick: {dq:.1e} in q, {dv:.1e} in v")
    assert dq < 1e-7 and dv < 1e-5


def test_controller_is_called_on_the_tick_grid_and_its_torque_held(robot):
    controller = Recording()
    q0, v0 = np.array([0.0, 0.4, 1.9, 0.4]), np.array([0.3, 0.5, -0.5, 0.2])
    traj = simulate(robot, controller, q0, v0, 0.6, "flight", rate=RATE)
    k = np.array(controller.times) * RATE
    assert np.all(np.abs(k - np.round(k)) < 1e-9)
    assert np.all(np.diff(np.round(k)) == 1)  # once per tick, no call at an event
    touchdown = traj.events_of("touchdown")[0]
    assert abs(touchdown.t * RATE - round(touchdown.t * RATE)) > 1e-6  # inside a tick
    # the torque before and after the impact is the one held since the last tick
    at = np.flatnonzero(traj.t == touchdown.t)
    assert at.size == 2 and traj.tau[at[0]] == traj.tau[at[1]] == traj.tau[at[0] - 1]


class StepAt:
    """0 N m until t_step, then tau (a torque step at a tick)."""

    def __init__(self, t_step: float, tau: float) -> None:
        self.t_step, self.tau = t_step, tau

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return self.tau if t >= self.t_step - 1e-12 else 0.0


@pytest.mark.parametrize(("tau", "kind"), [(80.0, "liftoff"), (-80.0, "slip")])
def test_torque_step_at_a_tick_releases_or_slips_at_that_tick(robot, tau, kind):
    """+80 N m on the bent upright robot needs lam_z < 0: the foot is released at the tick and
    the free foot rises; -80 N m keeps it pressed but outside the mu = 1 cone: a slip."""
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.3])
    traj = simulate(robot, StepAt(0.0105, tau), q0, np.zeros(4), 0.05, rate=RATE)
    event = traj.events[0]
    assert event.kind == kind and event.t == pytest.approx(0.011, abs=1e-15)
    assert traj.tau[traj.t < event.t].max() == 0.0
    if kind == "liftoff":
        assert event.info["tau_flight"] == tau and event.info["foot_acceleration"][1] > 0
        assert traj.lam[traj.t == event.t][0, 1] < 0  # the pinned contact would pull
        assert traj.phase[-1] == "flight" and traj.q[-1, 1] > 0
    else:
        lam = event.info["lam"]
        assert lam[1] > 0 and abs(lam[0]) > lam[1]


def test_continued_run_holds_the_torque_to_the_next_tick(robot):
    """A run stopped after its touchdown and continued with ``hold`` = the torque then held is
    the uninterrupted run (the tick grid is anchored at t = 0)."""
    world = World(mu=math.inf)
    q0, v0 = np.array([0.0, 0.0, math.pi / 2, 0.3]), np.zeros(4)
    whole = simulate(robot, Feedback(), q0, v0, 0.5, world=world, rate=RATE)
    first = simulate(
        robot, Feedback(), q0, v0, 0.5, world=world, rate=RATE, stop_after=("touchdown",)
    )
    phase, q, v = first.final
    t_td = first.events[-1].t
    rest = simulate(
        robot, Feedback(), q, v, 0.5, phase, world=world, rate=RATE, t0=t_td, hold=first.tau[-1]
    )
    joined = Trajectory.concatenate([first, rest])
    assert [e.kind for e in joined.events] == [e.kind for e in whole.events]
    assert np.array_equal(joined.t, whole.t)
    assert np.array_equal(joined.q, whole.q) and np.array_equal(joined.tau, whole.tau)


def test_bad_rate_raises(robot):
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.0])
    for rate in (0.0, -5.0, math.inf, math.nan):
        with pytest.raises(StateError, match=f"rate={rate}"):
            simulate(robot, Held(0.0), q0, np.zeros(4), 0.1, rate=rate)
    with pytest.raises(StateError, match="substeps=0"):
        simulate(robot, Held(0.0), q0, np.zeros(4), 0.1, rate=RATE, substeps=0)
    with pytest.raises(StateError, match="hold=nan"):
        simulate(robot, Held(0.0), q0, np.zeros(4), 0.1, rate=RATE, t0=0.0005, hold=math.nan)
    with pytest.raises(StateError, match="hold"):
        simulate(robot, Held(0.0), q0, np.zeros(4), 0.1, hold=1.0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_non_finite_state_raises(robot):
    """An overflowing state (a rate of 1e200 rad/s) is an error, not a silent NaN run."""
    q0, v0 = np.array([0.0, 2.0, 1.0, 0.5]), np.array([0.0, 0.0, 1e200, 0.0])
    with pytest.raises(SimulationError, match="non-finite"):
        simulate(robot, Held(0.0), q0, v0, 0.01, "flight", rate=RATE)
