"""Hybrid simulator against analytic answers: ballistic flight, free fall, energy, events.

The simulator's default world is mu = 1 on flat ground at z = 0; the runs that test the paper's
ideal contact say ``mu=math.inf``. The ground profile (steps) is tested in tests/test_world.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop import load_acrobot
from pinhop.contact.laws import stance_dynamics
from pinhop.errors import ControllerError, ModelError, SimulationError, StateError
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Trajectory
from pinhop.world import World

G = 9.81


class Passive:
    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


class Constant:
    def __init__(self, tau: float) -> None:
        self.tau = tau

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return self.tau


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def test_passive_flight_conserves_momentum_and_follows_parabola(robot):
    q0 = np.array([0.0, 1.0, 1.0, 0.5])
    v0 = np.array([1.0, 3.0, 2.0, -1.0])
    traj = simulate(robot, Passive(), q0, v0, 0.5, phase="flight")
    assert traj.events == []
    L0 = robot.angular_momentum(q0, v0)
    c0, vc0 = robot.com(q0), robot.com_velocity(q0, v0)
    ts = np.linspace(0.0, 0.5, 201)
    qs, vs = traj.sample(ts)
    for t, q, v in zip(ts, qs, vs, strict=True):
        assert abs(robot.angular_momentum(q, v) - L0) <= 1e-9 * abs(L0)
        parabola = c0 + vc0 * t + 0.5 * np.array([0.0, -G]) * t**2
        assert np.linalg.norm(robot.com(q) - parabola) <= 1e-9


def test_drop_without_rotation_touches_down_at_free_fall_time(robot):
    z0 = 0.3
    traj = simulate(
        robot, Passive(), np.array([0.0, z0, math.pi / 2, 0.0]), np.zeros(4), 1.0, "flight"
    )
    touchdown = traj.events_of("touchdown")
    assert len(touchdown) == 1
    assert abs(touchdown[0].t - math.sqrt(2 * z0 / G)) < 1e-8
    # an upright vertical drop ends at rest, and stays in stance (lam_z = weight)
    assert np.abs(touchdown[0].info["v_plus"]).max() < 1e-12
    assert traj.phase[-1] == "stance"
    assert np.allclose(traj.lam[-1], [0.0, 2.0 * G], atol=1e-9)


def test_passive_stance_conserves_energy_while_pushing(robot):
    q0 = np.array([0.0, 0.0, math.pi / 3, 2.0])
    traj = simulate(robot, Passive(), q0, np.zeros(4), 0.35, phase="stance")
    assert traj.events == []
    assert traj.lam[:, 1].min() > 0
    energies = np.array([robot.energy(q, v) for q, v in zip(traj.q, traj.v, strict=True)])
    mass, length = robot.total_mass, robot.params.l1
    assert np.abs(energies - energies[0]).max() <= 1e-8 * mass * G * length
    assert np.abs(traj.q[:, :2]).max() < 1e-12  # the foot stays pinned


@pytest.mark.parametrize(
    ("theta", "point"), [((math.pi / 4, 0.0), "elbow"), ((math.pi / 3, 2.0), "tip")]
)
def test_tipping_stance_ends_in_fall_when_a_point_reaches_ground(robot, theta, point):
    q0 = np.array([0.0, 0.0, *theta])
    traj = simulate(robot, Passive(), q0, np.zeros(4), 5.0, phase="stance", mu=math.inf)
    assert [e.kind for e in traj.events] == ["fall"]
    fall = traj.events[0]
    assert fall.info["point"] == point and fall.info["surface"] == "top"
    heights = {"elbow": robot.elbow_position, "tip": robot.tip_position}
    assert abs(heights[point](fall.q)[1]) < 1e-9
    qs, _ = traj.sample(np.linspace(0.0, fall.t - 1e-3, 100))
    assert min(heights[point](q)[1] for q in qs) > 0
    assert traj.lam[:, 1].min() > 0


class Recording:
    """A smooth feedback torque that records every state it is asked about."""

    def __init__(self) -> None:
        self.calls: list[tuple[float, bytes, bytes, str]] = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        self.calls.append((t, q.tobytes(), v.tobytes(), phase))
        return -8.0 * (q[3] - 0.6) - 0.8 * v[3] + 3.0 * math.sin(5.0 * t)


def test_log_matches_the_general_pinocchio_route(robot):
    """The simulator's fast dynamics (pinned-foot stance, ABA flight) against stance_dynamics
    (pin.forwardDynamics on the KKT system) and the flight ABA, at every logged sample of a run
    with a flight, a touchdown and a stance; each state is asked of the controller once."""
    controller = Recording()
    q0 = np.array([0.0, 0.4, 1.9, 0.4])
    v0 = np.array([0.3, 0.5, -0.5, 0.2])
    traj = simulate(robot, controller, q0, v0, 2.0, phase="flight", mu=math.inf)
    assert [e.kind for e in traj.events][:1] == ["touchdown"]
    assert {"stance", "flight"} <= set(traj.phase)
    for q, v, a, lam, tau, phase in zip(
        traj.q, traj.v, traj.a, traj.lam, traj.tau, traj.phase, strict=True
    ):
        if phase == "stance":
            ref = stance_dynamics(robot, q, v, tau)
            ref_a, ref_lam = ref.a, ref.lam
        else:
            ref_a, ref_lam = robot.flight_acceleration(q, v, tau), np.zeros(2)
        scale = max(1.0, np.abs(ref_a).max(), np.abs(ref_lam).max())
        assert np.abs(a - ref_a).max() <= 1e-12 * scale
        assert np.abs(lam - ref_lam).max() <= 1e-12 * scale
    assert len(controller.calls) == len(set(controller.calls))


class StanceFlight:
    def __init__(self, stance: float, flight: float) -> None:
        self.stance, self.flight = stance, flight

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return self.stance if phase == "stance" else self.flight


def test_liftoff_is_taken_when_the_free_foot_rises(robot):
    # a strong elbow torque on a bent robot unloads the foot; the same torque in flight lifts it
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.3])
    traj = simulate(robot, StanceFlight(-20.0, -20.0), q0, np.zeros(4), 0.1, mu=math.inf)
    liftoff = traj.events[0]
    assert liftoff.kind == "liftoff"
    assert abs(traj.lam[traj.t <= liftoff.t, 1][-1]) < 1e-8
    assert liftoff.info["foot_acceleration"][1] > 0
    after = traj.t > liftoff.t
    assert np.all(traj.phase[after] == "flight")
    assert traj.q[after, 1].min() > 0
    assert np.all(traj.lam[after] == 0.0)


def test_liftoff_with_downward_foot_acceleration_is_inconsistent(robot):
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.3])
    traj = simulate(robot, StanceFlight(-10.0, 10.0), q0, np.zeros(4), 0.5, mu=math.inf)
    assert [e.kind for e in traj.events] == ["inconsistent_liftoff"]
    assert traj.events[0].info["foot_acceleration"][1] <= 0
    assert traj.events[0].info["tau_flight"] == 10.0


def test_inconsistent_liftoff_stops_the_run(robot):
    # the passive falling rod: lam_z reaches 0 while the free foot would accelerate downward
    q0 = np.array([0.0, 0.0, math.pi / 2 + 0.05, 0.0])
    traj = simulate(robot, Passive(), q0, np.zeros(4), 5.0, phase="stance", mu=math.inf)
    assert [e.kind for e in traj.events] == ["inconsistent_liftoff"]
    assert traj.events[0].info["foot_acceleration"][1] <= 0
    assert traj.t[-1] == pytest.approx(traj.events[0].t)


def test_torque_is_clipped_and_logged(robot):
    q0 = np.array([0.0, 1.0, math.pi / 2, 0.0])
    traj = simulate(robot, Constant(1e3), q0, np.zeros(4), 0.05, phase="flight")
    assert np.all(traj.tau_saturated)
    assert np.allclose(traj.tau, robot.torque_limit)


def test_event_cap_raises(robot):
    # a robot dropped upright bounces never, so provoke events with repeated small hops
    class Hopper:
        def torque(self, t, q, v, phase):
            return -20.0 if phase == "stance" else 20.0

    with pytest.raises(SimulationError, match="max_events"):
        simulate(
            robot,
            Hopper(),
            np.array([0.0, 0.0, math.pi / 2, 0.3]),
            np.zeros(4),
            20.0,
            mu=math.inf,
            max_events=1,
        )


def test_save_and_load_roundtrip(robot, tmp_path):
    z0 = 0.2
    traj = simulate(
        robot, Passive(), np.array([0.0, z0, 1.2, 0.4]), np.array([0, 0, 1.0, 0]), 0.6, "flight"
    )
    path = tmp_path / "traj.npz"
    traj.save(path)
    back = Trajectory.load(path)
    for name in ("t", "q", "v", "a", "tau", "lam"):
        assert np.array_equal(getattr(traj, name), getattr(back, name))
    assert list(back.phase) == list(traj.phase)
    assert [e.kind for e in back.events] == [e.kind for e in traj.events]
    ts = np.linspace(0.0, traj.t_end, 57)
    assert np.abs(back.sample(ts)[0] - traj.sample(ts)[0]).max() < 1e-6


@pytest.mark.parametrize("bad", [math.nan, math.inf, "x"])
def test_controller_returning_nonsense_raises(robot, bad):
    with pytest.raises(ControllerError, match="expected"):
        simulate(robot, Constant(bad), np.array([0.0, 1.0, 1.0, 0.0]), np.zeros(4), 0.1, "flight")


def test_bad_starts_raise(robot):
    q_air = np.array([0.0, 0.2, math.pi / 2, 0.0])
    with pytest.raises(StateError, match="foot at height"):
        simulate(robot, Passive(), q_air, np.zeros(4), 0.1, phase="stance")
    with pytest.raises(StateError, match="foot velocity"):
        simulate(robot, Passive(), np.array([0, 0, 1.5, 0.0]), np.array([0.1, 0, 0, 0]), 0.1)
    with pytest.raises(StateError, match="phase"):
        simulate(robot, Passive(), q_air, np.zeros(4), 0.1, phase="air")
    with pytest.raises(StateError, match="not finite"):
        simulate(robot, Passive(), np.array([0, 0, math.nan, 0.0]), np.zeros(4), 0.1)
    with pytest.raises(StateError, match="below the ground"):
        simulate(robot, Passive(), np.array([0, 0, -0.3, 0.0]), np.zeros(4), 0.1)
    with pytest.raises(StateError, match="t_end"):
        simulate(robot, Passive(), q_air, np.zeros(4), -1.0, phase="flight")


def test_slip_in_stance_uses_the_worlds_mu(robot):
    """The slip is located where |lam_x| = mu lam_z for the world's mu (independently: the
    general KKT route at the event state), and only from mu: the same run on the default world
    (mu = 1) lasts longer, and the mu= shorthand is that world."""
    q0 = np.array([0.0, 0.0, math.pi / 2 - 0.3, 0.0])  # |lam_x| / lam_z grows from 0.26
    slips = {}
    for mu in (0.4, 0.6):
        traj = simulate(robot, Passive(), q0, np.zeros(4), 5.0, world=World(mu=mu))
        slip = traj.events[-1]
        assert slip.kind == "slip" and slip.info["at"] == "stance" and slip.info["mu"] == mu
        lam = stance_dynamics(robot, slip.q, slip.v, 0.0).lam
        assert abs(abs(lam[0]) - mu * lam[1]) < 1e-8
        ratios = np.abs(traj.lam[:-1, 0]) / traj.lam[:-1, 1]
        assert ratios.max() < mu
        shorthand = simulate(robot, Passive(), q0, np.zeros(4), 5.0, mu=mu)
        assert shorthand.events[-1].t == slip.t
        slips[mu] = slip.t
    assert slips[0.4] < slips[0.6]
    default = simulate(robot, Passive(), q0, np.zeros(4), 5.0)
    assert default.events[-1].t > slips[0.6]


def test_stance_that_starts_outside_the_cone_slips_at_once(robot):
    q0 = np.array([0.0, 0.0, math.pi / 4, 0.0])  # |lam_x| / lam_z = 0.75 at rest
    traj = simulate(robot, Passive(), q0, np.zeros(4), 1.0, mu=0.7)
    assert [(e.kind, e.t, e.info["at"]) for e in traj.events] == [("slip", 0.0, "stance")]
    assert abs(traj.lam[0, 0]) > 0.7 * traj.lam[0, 1]
    assert simulate(robot, Passive(), q0, np.zeros(4), 0.05, mu=0.8).events == []


def test_impact_outside_the_cone_is_a_slip_at_touchdown(robot):
    """An upright drop with horizontal speed: its no-slip impulse is the change of linear
    momentum m (vcom+ - vcom-), with |Lambda_x| / Lambda_z = r (about 0.144); on mu = 1.05 r it
    sticks, on mu = 0.95 r the same touchdown is a slip (no sliding impact is modelled)."""
    q0, v0 = np.array([0.0, 0.2, math.pi / 2, 0.0]), np.array([2.0, 0.0, 0.0, 0.0])
    ideal = simulate(robot, Passive(), q0, v0, 0.3, "flight", mu=math.inf)
    impulse = ideal.events[0].info["impulse"]
    ratio = abs(impulse[0]) / impulse[1]
    sticks = simulate(robot, Passive(), q0, v0, 0.3, "flight", mu=1.05 * ratio)
    touchdown = sticks.events[0]
    assert touchdown.kind == "touchdown"
    v_plus = touchdown.info["v_plus"]
    momentum = robot.total_mass * (
        robot.com_velocity(touchdown.q, v_plus) - robot.com_velocity(touchdown.q, touchdown.v)
    )
    assert np.abs(touchdown.info["impulse"] - momentum).max() < 1e-12
    assert np.array_equal(touchdown.info["impulse"], impulse)
    slips = simulate(robot, Passive(), q0, v0, 0.3, "flight", mu=0.95 * ratio)
    assert [e.kind for e in slips.events] == ["slip"]
    slip = slips.events[0]
    assert slip.info["at"] == "touchdown" and slip.info["mu"] == 0.95 * ratio
    assert slip.info["impulse_outside_cone"] and not slip.info["impulse_pulls"]
    assert slip.t == touchdown.t and np.array_equal(slip.info["impulse"], impulse)
    assert slips.final[0] == "flight" and slips.t_end == slip.t


def test_world_and_mu_together_are_refused(robot):
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.0])
    with pytest.raises(ModelError, match="both given"):
        simulate(robot, Passive(), q0, np.zeros(4), 0.1, world=World(), mu=1.0)
    with pytest.raises(ModelError, match=r"mu=-1.*expected a friction coefficient > 0"):
        simulate(robot, Passive(), q0, np.zeros(4), 0.1, mu=-1.0)
    with pytest.raises(ModelError, match=r"expected a pinhop\.world\.World"):
        simulate(robot, Passive(), q0, np.zeros(4), 0.1, world=0.5)


def test_run_stopped_after_touchdown_continues_from_post_impact_state(robot):
    q0, v0 = np.array([0.0, 0.3, 1.3, 1.0]), np.array([0.3, 0.0, 0.5, 0.0])
    whole = simulate(robot, Passive(), q0, v0, 1.0, phase="flight")
    first = simulate(robot, Passive(), q0, v0, 1.0, phase="flight", stop_after=("touchdown",))
    assert [e.kind for e in first.events] == ["touchdown"]
    phase, q, v = first.final
    touchdown = first.events[0]
    assert phase == "stance" and q[1] == 0.0
    assert np.array_equal(v, touchdown.info["v_plus"])
    rest = simulate(robot, Passive(), q, v, 1.0, phase=phase, t0=touchdown.t)
    joined = Trajectory.concatenate([first, rest])
    assert [e.kind for e in joined.events] == [e.kind for e in whole.events]
    assert joined.events[-1].t == pytest.approx(whole.events[-1].t, abs=1e-9)
    ts = np.linspace(0.0, min(joined.t_end, whole.t_end), 50)
    assert np.abs(joined.sample(ts)[0] - whole.sample(ts)[0]).max() < 1e-8


@pytest.mark.parametrize(("flight_torque", "kind"), [(80.0, "liftoff"), (-80.0, None)])
def test_stance_that_would_pull_from_the_start_lifts_off_at_once(robot, flight_torque, kind):
    # +80 N m on the bent upright robot needs lam_z < 0 at t = 0: no stance can be integrated
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.3])
    traj = simulate(robot, StanceFlight(80.0, flight_torque), q0, np.zeros(4), 0.05)
    first = traj.events[0]
    assert first.t == 0.0
    assert first.kind == (kind or "inconsistent_liftoff")
    assert (first.info["foot_acceleration"][1] > 0) == (kind == "liftoff")
    assert traj.lam[0, 1] < 0  # logged, so the pull is visible


def test_final_is_the_last_state_when_no_event_ends_the_run():
    robot = load_acrobot()

    class Passive:
        def torque(self, t, q, v, phase):
            return 0.0

    q0, v0 = np.array([0.0, 2.0, 1.3, 0.4]), np.array([0.5, 1.0, 0.2, -0.3])
    traj = simulate(robot, Passive(), q0, v0, 0.2, "flight")
    assert not traj.events
    phase, q, v = traj.final
    assert phase == "flight"
    assert np.allclose(q, traj.q[-1], atol=1e-12) and np.allclose(v, traj.v[-1], atol=1e-12)
    assert not np.allclose(q, q0)
