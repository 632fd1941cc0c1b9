"""The world: ground profile and friction, and the simulator on stepped ground.

Oracles: the ballistic touchdown time of a non-rotating drop onto the step height under it; the
translation invariance of the dynamics (a stance on a step top at height h is the flat-ground
stance shifted by h); energy conservation of a passive stance up to a fall onto a lower step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop import Ground, ModelError, World, load_acrobot
from pinhop.sim.simulate import simulate

G = 9.81


class Passive:
    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def test_ground_height_profile():
    flat = Ground.flat(0.3)
    assert flat.height(-5.0) == flat.height(7.0) == 0.3
    assert Ground() == Ground.flat() and Ground().height(1.0) == 0.0
    ground = Ground.steps([(0.5, 0.02), (1.5, -0.01)], base=0.005)
    assert ground == Ground((0.5, 1.5), (0.005, 0.02, -0.01))
    assert ground.height(0.0) == 0.005
    assert ground.height(0.5) == 0.02  # an edge belongs to the step on its right
    assert ground.height(np.nextafter(0.5, 0.0)) == 0.005
    assert ground.height(1.0) == 0.02
    assert ground.height(1.5) == ground.height(9.0) == -0.01


def test_world_defaults_and_ideal_contact():
    world = World()
    assert world.mu == 1.0 and world.ground == Ground.flat() and not world.ideal
    assert World(mu=math.inf).ideal
    assert isinstance(World(mu=2).mu, float)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Ground((0.5, 0.5), (0.0, 0.1, 0.2)), r"edges=\(0\.5, 0\.5\).*strictly increasing"),
        (lambda: Ground((1.0, 0.5), (0.0, 0.1, 0.2)), "strictly increasing"),
        (lambda: Ground((0.5,), (0.0,)), r"1 edges and 1 heights.*= 2"),
        (lambda: Ground((), (math.nan,)), r"heights=\(nan,\).*finite"),
        (lambda: Ground((math.inf,), (0.0, 1.0)), "finite"),
        (lambda: Ground(3.0, (0.0,)), "expected a sequence"),
        (lambda: Ground.steps([(0.5,)]), r"\(x \[m\], height \[m\]\) pairs"),
        (lambda: World(mu=0.0), r"mu=0\.0, expected a friction coefficient > 0"),
        (lambda: World(mu=-1.0), "mu=-1.0"),
        (lambda: World(mu=math.nan), "mu=nan"),
        (lambda: World(mu="1"), "mu='1'"),
        (lambda: World(mu=True), "mu=True"),
        (lambda: World(ground=0.0), r"ground=0\.0, expected a pinhop\.world\.Ground"),
    ],
)
def test_bad_world_raises(make, match):
    with pytest.raises(ModelError, match=match):
        make()


def _ballistic_time(z0: float, vz: float, h: float) -> float:
    """Time for z0 + vz t - g t^2 / 2 to come down to h."""
    return (vz + math.sqrt(vz * vz + 2.0 * G * (z0 - h))) / G


@pytest.mark.parametrize(("h", "edge"), [(0.12, 0.2), (-0.08, 0.2), (0.12, -1.0)])
def test_touchdown_on_a_step_at_the_ballistic_time(robot, h, edge):
    """A non-rotating upright robot flies over an edge and lands on the step beyond it (higher
    or lower than the take-off ground), or on a raised ground from the start (edge behind)."""
    z0, vx, vz = 0.3, 1.0, 0.5
    world = World(ground=Ground.steps([(edge, h)]))
    q0, v0 = np.array([0.0, z0, math.pi / 2, 0.0]), np.array([vx, vz, 0.0, 0.0])
    traj = simulate(robot, Passive(), q0, v0, 1.0, "flight", world=world)
    touchdown = traj.events[0]
    assert touchdown.kind == "touchdown"
    t_td = _ballistic_time(z0, vz, h)
    assert vx * t_td > edge  # it lands beyond the edge
    assert abs(touchdown.t - t_td) < 1e-9
    assert abs(touchdown.q[1] - h) < 1e-9
    phase = traj.final[0]
    after = traj.t > touchdown.t
    assert phase == "stance" and np.all(traj.q[after, 1] == h)  # placed on the step, pinned
    assert np.all(traj.phase[after] == "stance")


def test_foot_running_into_a_riser_is_a_fall(robot):
    """Low over the ground, the foot meets the riser of a 0.2 m step: a fall of the foot at the
    time it reaches the edge (risers are no contact surfaces)."""
    world = World(ground=Ground.steps([(0.5, 0.2)]))
    q0, v0 = np.array([0.0, 0.1, math.pi / 2, 0.0]), np.array([4.0, 0.5, 0.0, 0.0])
    traj = simulate(robot, Passive(), q0, v0, 1.0, "flight", world=world)
    assert [e.kind for e in traj.events] == ["fall"]
    fall = traj.events[0]
    assert fall.info == {"point": "foot", "phase": "flight", "surface": "riser"}
    assert abs(fall.t - 0.125) < 1e-9
    assert 0.0 < fall.q[1] < 0.2


def test_stance_on_a_step_is_the_flat_stance_shifted(robot):
    """Translation invariance: a driven stance on a step top at h (foot at x = 2) and the same
    stance on flat ground at z = 0 (foot at x = 0) have the same angles, forces and slip time."""

    class Swing:
        def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
            return 6.0 * math.sin(4.0 * t) - 2.0 * v[3]

    q0 = np.array([0.0, 0.0, math.pi / 2 - 0.3, 0.4])
    h = 0.35
    stepped = World(ground=Ground.steps([(1.0, -0.2), (1.5, h), (3.0, 0.0)]), mu=0.8)
    on_step = simulate(
        robot, Swing(), q0 + np.array([2.0, h, 0.0, 0.0]), np.zeros(4), 2.0, world=stepped
    )
    flat = simulate(robot, Swing(), q0, np.zeros(4), 2.0, world=World(mu=0.8))
    assert [e.kind for e in on_step.events] == [e.kind for e in flat.events] == ["slip"]
    assert on_step.events[0].t == pytest.approx(flat.events[0].t, abs=1e-12)
    assert np.all(on_step.q[:, :2] == [2.0, h])
    n = min(on_step.t.size, flat.t.size)
    assert np.abs(on_step.q[:n, 2:] - flat.q[:n, 2:]).max() < 1e-10
    assert np.abs(on_step.lam[:n] - flat.lam[:n]).max() < 1e-8


def test_elbow_falls_onto_the_lower_step(robot):
    """Standing on a ledge 0.2 m high that ends at x = 0.3, the passive rod tips forward; its
    elbow passes the ledge's level and falls onto the ground below (z = 0) with the energy it
    started with (ideal contact, so that only the fall ends the stance)."""
    world = World(ground=Ground.steps([(0.3, 0.0)], base=0.2), mu=math.inf)
    q0 = np.array([0.0, 0.2, math.pi / 2 - 0.2, 0.0])
    traj = simulate(robot, Passive(), q0, np.zeros(4), 5.0, world=world)
    assert [e.kind for e in traj.events] == ["fall"]
    fall = traj.events[0]
    assert fall.info == {"point": "elbow", "phase": "stance", "surface": "top"}
    elbow = robot.elbow_position(fall.q)
    assert elbow[0] > 0.3 and abs(elbow[1]) < 1e-9
    before = [robot.elbow_position(q) for q in traj.q[:-1]]
    assert all(z > world.ground.height(x) for x, z in before)
    assert min(z for _, z in before) < 0.2  # it went below the ledge's level first
    e0 = robot.energy(q0, np.zeros(4))
    assert abs(robot.energy(fall.q, fall.v) - e0) < 1e-8 * robot.weight


def test_bad_starts_on_stepped_ground(robot):
    from pinhop.errors import StateError

    world = World(ground=Ground.steps([(0.5, 0.1)]))
    with pytest.raises(StateError, match=r"expected the ground's h\(x=0\.6 m\) = 0\.1 m"):
        simulate(robot, Passive(), np.array([0.6, 0.0, 1.5, 0.0]), np.zeros(4), 0.1, world=world)
    with pytest.raises(StateError, match=r"foot below the ground, z=0\.05 m < h\(x=0\.6 m\)"):
        q0 = np.array([0.6, 0.05, 1.5, 0.0])
        simulate(robot, Passive(), q0, np.zeros(4), 0.1, "flight", world=world)
