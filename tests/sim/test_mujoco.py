"""MuJoCo's model of the acrobot against Pinocchio's, and pinhop controllers on MuJoCo's plant.

Physics against physics: the MJCF writer's model has Pinocchio's mass matrix and bias forces;
its passive flight (RK4) conserves the angular momentum about the CoM, keeps the CoM on its
parabola and follows pinhop's flight; the plant's contact force obeys Newton's law for the whole
robot and is MuJoCo's own contact force in world axes; a balance controller holds an
equilibrium on the soft contact, with MuJoCo's contact force beside Pinocchio's lambda; the
nominal gait (pinhop's plan and controllers on the default robot) hops on MuJoCo's plant.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from pinhop.contact.laws import stance_dynamics
from pinhop.control.qp.solver import StanceQP
from pinhop.errors import ModelError, SimulationError, StateError
from pinhop.gait import run_gait
from pinhop.paper.phase_a.controller import BalanceController, equilibrium_theta1
from pinhop.push import Push
from pinhop.robot.model import AcrobotParams, load_acrobot
from pinhop.sim.mujoco.diagnostics import foot_creep, passive_speed, stance_forces
from pinhop.sim.mujoco.mjcf import SITES, write_mjcf
from pinhop.sim.mujoco.plant import MujocoPlant, simulate_mujoco
from pinhop.sim.simulate import simulate
from pinhop.world import Ground, World

THETA2_EQ = math.radians(-67.8)  # the gait's balanced posture (phase B starts there)
THETA1_OFFSET = math.radians(0.03)  # start offset of the balance run (see test below)
SETTLE = 0.025  # [s] the soft contact's start transient (about 6 of solref's 4 ms)
LAMBDA_TOL = 0.005  # fraction of the weight: the soft contact vs the pinned one, after SETTLE
CREEP_TOL = 5e-5  # [m] foot drift over the 2 s stance (the start transient's sliding included)
SETTLED_CREEP_TOL = 1e-6  # [m] foot drift after SETTLE


class Passive:
    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        return 0.0


class Recorder(Passive):
    def __init__(self) -> None:
        self.events: list = []

    def on_event(self, event) -> None:
        self.events.append(event)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def theta_eq(robot):
    return np.array([equilibrium_theta1(robot, THETA2_EQ), THETA2_EQ])


def _random_states(seed: int, n: int = 50):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-3.0, 3.0, 4), rng.uniform(-5.0, 5.0, 4)


def _full_mass(plant: MujocoPlant) -> np.ndarray:
    mass = np.zeros((4, 4))
    mujoco.mj_fullM(plant.model, plant.data, mass)
    return mass


# ---------------------------------------------------------------- the model
def test_qpos_is_pinhop_q(robot):
    plant = MujocoPlant(robot, 1.0)
    model = plant.model
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)]
    assert names == ["x", "z", "theta1", "theta2"]
    assert list(model.jnt_qposadr) == [0, 1, 2, 3]
    for q, v in _random_states(0):
        plant.set_state(q, v)
        points = plant.data.site_xpos[[plant.model.site(n).id for n in SITES]]
        assert np.abs(points[:, 1]).max() == 0.0  # planar
        assert np.abs(points[:, [0, 2]] - robot.points(q)).max() < 1e-12
        assert np.abs(plant.data.subtree_com[1][[0, 2]] - robot.com(q)).max() < 1e-12


def test_mass_matrix_and_bias_match_pinocchio(robot):
    plant = MujocoPlant(robot, 1.0)
    worst_mass = worst_bias = 0.0
    for q, v in _random_states(1):
        plant.set_state(q, v)
        worst_mass = max(worst_mass, np.abs(_full_mass(plant) - robot.mass_matrix(q)).max())
        worst_bias = max(worst_bias, np.abs(plant.data.qfrc_bias - robot.bias(q, v)).max())
    print(f"\nMuJoCo vs Pinocchio, 50 states: |dM| <= {worst_mass:.1e}, |dh| <= {worst_bias:.1e}")
    assert worst_mass < 1e-10
    assert worst_bias < 1e-10


def test_model_from_other_parameters(robot):
    params = AcrobotParams(
        m1=1.3, m2=0.7, l1=0.9, l2=1.2, c1=0.35, c2=0.7, I1=0.1, I2=0.05, torque_limit=25.0
    )
    other = load_acrobot(params=params)
    plant_model = mujoco.MjModel.from_xml_string(write_mjcf(params, 0.8))
    data = mujoco.MjData(plant_model)
    for q, v in _random_states(2, 10):
        data.qpos[:], data.qvel[:] = q, v
        mujoco.mj_forward(plant_model, data)
        mass = np.zeros((4, 4))
        mujoco.mj_fullM(plant_model, data, mass)
        assert np.abs(mass - other.mass_matrix(q)).max() < 1e-10
        assert np.abs(data.qfrc_bias - other.bias(q, v)).max() < 1e-10
    assert list(plant_model.actuator_ctrlrange[0]) == [-25.0, 25.0]
    assert plant_model.pair_friction[0][:2].tolist() == [0.8, 0.8]
    assert plant_model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert plant_model.opt.timestep == 0.5e-3


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"world": 0.0}, "mu=0.0"),
        ({"world": World(mu=math.inf)}, "mu=inf is pinhop's ideal"),
        ({"world": "ice"}, "world='ice'"),
        ({"integrator": "leapfrog"}, "integrator='leapfrog'"),
        ({"foot_radius": -0.01}, "foot_radius=-0.01"),
        ({"solref": (0.004,)}, "solref="),
        ({"timestep": 0.0}, "timestep=0.0"),
    ],
)
def test_bad_mjcf_settings_raise(robot, kwargs, match):
    settings = {"world": 1.0, **kwargs}
    with pytest.raises(ModelError, match=match):
        write_mjcf(robot, settings.pop("world"), **settings)


def test_passive_flight_rk4_matches_pinhop_and_conservation(robot):
    """RK4 at 1 ms over 1 s; RK4's global error is O(h^4) (measured 3e-13 in q, 1e-12 in v)."""
    q0, v0 = np.array([0.0, 10.0, 1.0, 0.5]), np.array([1.0, 3.0, 2.0, -1.0])
    plant = MujocoPlant(robot, 1.0, timestep=1e-3, integrator="RK4")
    plant.set_state(q0, v0)
    ts = np.arange(1001) * 1e-3
    states = [(q0, v0)]
    for _ in ts[1:]:
        mujoco.mj_step(plant.model, plant.data)
        states.append((plant.data.qpos.copy(), plant.data.qvel.copy()))
    assert plant.data.ncon == 0
    reference = simulate(robot, Passive(), q0, v0, 1.0, phase="flight", rtol=1e-12, atol=1e-12)
    qs, vs = reference.sample(ts)
    momentum0, com0, com_rate0 = (
        robot.angular_momentum(q0, v0),
        robot.com(q0),
        robot.com_velocity(q0, v0),
    )
    for t, (q, v), q_ref, v_ref in zip(ts, states, qs, vs, strict=True):
        assert abs(robot.angular_momentum(q, v) - momentum0) < 1e-12
        parabola = com0 + com_rate0 * t + 0.5 * np.array([0.0, -robot.g]) * t**2
        assert np.abs(robot.com(q) - parabola).max() < 1e-11
        assert np.abs(q - q_ref).max() < 1e-10
        assert np.abs(v - v_ref).max() < 1e-10
    mujoco.mj_subtreeVel(plant.model, plant.data)  # MuJoCo's own L about the CoM (about -y)
    assert -plant.data.subtree_angmom[1][1] == pytest.approx(momentum0, abs=1e-12)


# ---------------------------------------------------------------- the plant
@pytest.fixture(scope="module")
def balance_run(robot, theta_eq):
    """The balance controller on MuJoCo for 2 s from theta1_eq + 0.03 deg.

    The offset is small because the controller's region of attraction at this posture is:
    on pinhop's own simulator 0.05 deg comes back, 0.2 deg does not (it drifts off along the
    equilibria), so the run tests MuJoCo's plant, not the controller's reach.
    """
    controller = BalanceController(robot, theta_eq, StanceQP(robot, mu=0.9))
    q0 = np.array([0.0, 0.0, theta_eq[0] + THETA1_OFFSET, theta_eq[1]])
    return simulate_mujoco(robot, controller, q0, np.zeros(4), 2.0, mu=1.0), q0


def test_balance_holds_on_mujoco(robot, theta_eq, balance_run):
    traj, q0 = balance_run
    assert traj.events == []
    assert np.all(traj.phase == "stance")
    assert traj.t[-1] == pytest.approx(2.0)
    ticks = traj.tau[:-1].reshape(-1, 2)  # 1 kHz on 0.5 ms steps: each torque held two steps
    assert np.all(ticks[:, 0] == ticks[:, 1]) and np.any(np.diff(ticks[:, 0]) != 0)
    error = np.degrees(np.abs(traj.q[-1, 2:] - theta_eq))
    reference = simulate(
        robot, BalanceController(robot, theta_eq, StanceQP(robot, mu=0.9)), q0, np.zeros(4), 2.0
    )
    gap = np.degrees(np.abs(traj.q[:, 2:] - reference.sample(traj.t)[0][:, 2:]).max(axis=0))
    (creep,) = foot_creep(traj)
    settled = traj.q[traj.t >= SETTLE, 0]
    print(
        f"\nbalance on MuJoCo, 2 s: final |theta - theta_eq| = {error} deg, vs pinhop's run "
        f"max |d theta| = {gap} deg; foot creep {creep.drift * 1e6:.1f} um (excursion "
        f"{creep.excursion * 1e6:.1f} um, {abs(settled[-1] - settled[0]) * 1e6:.4f} um after "
        f"{SETTLE * 1e3:.0f} ms); foot height {traj.q[-1, 1] * 1e6:.2f} um at the end, "
        f"{traj.q[:, 1].min() * 1e6:.2f} um at the lowest"
    )
    assert error.max() < 1.0  # started 0.03 deg off: within the controller's slow convergence
    assert abs(creep.drift) < CREEP_TOL and creep.excursion < CREEP_TOL
    assert np.abs(settled - settled[0]).max() < SETTLED_CREEP_TOL
    assert creep.drift == traj.q[-1, 0] - traj.q[0, 0]


def test_without_the_controller_it_falls(robot, theta_eq):
    q0 = np.array([0.0, 0.0, theta_eq[0] + THETA1_OFFSET, theta_eq[1]])
    traj = simulate_mujoco(robot, Passive(), q0, np.zeros(4), 2.0, mu=1.0)
    (fall,) = traj.events
    assert fall.kind == "fall" and fall.info["point"] in ("elbow", "tip")
    assert fall.t < 2.0 and traj.t[-1] == fall.t


def test_contact_force_is_mujocos_in_world_axes_and_obeys_newton(robot, balance_run):
    traj, _ = balance_run
    stance = np.flatnonzero(traj.lam[:, 1] > 0)
    plant = MujocoPlant(robot, 1.0)
    wrench = np.zeros(6)
    for k in stance[:: len(stance) // 40]:
        plant.set_state(traj.q[k], traj.v[k], traj.tau[k])
        (contact,) = plant.data.contact
        mujoco.mj_contactForce(plant.model, plant.data, 0, wrench)
        world = contact.frame.reshape(3, 3).T @ wrench[:3]  # on geom2, the foot
        assert contact.geom2 == plant.model.geom("foot").id
        assert np.abs(world[[0, 2]] - traj.lam[k]).max() < 1e-9
        assert np.abs(plant.data.qacc - traj.a[k]).max() < 1e-9
    com_acc = np.array(
        [
            robot.com_jacobian(q) @ a + robot.com_drift(q, v)
            for q, v, a in zip(traj.q, traj.v, traj.a, strict=True)
        ]
    )
    newton = robot.total_mass * com_acc - traj.lam - np.array([0.0, -robot.weight])
    assert np.abs(newton).max() < 1e-9


def test_contact_force_beside_pinocchios_lambda(robot, balance_run):
    traj, _ = balance_run
    settled = traj.t >= SETTLE
    pinned = np.array(
        [
            stance_dynamics(robot, q, v, tau).lam
            for q, v, tau in zip(traj.q[settled], traj.v[settled], traj.tau[settled], strict=True)
        ]
    )
    gap = np.abs(traj.lam[settled] - pinned) / robot.weight
    print(
        f"\nMuJoCo lam - Pinocchio lam after {SETTLE * 1e3:.0f} ms: max (x, z) "
        f"{gap.max(axis=0) * 100} % of the weight, rms {np.sqrt((gap**2).mean(axis=0)) * 100} %; "
        f"start transient: lam_z from 0 to {traj.lam[~settled, 1].max():.2f} N "
        f"(weight {robot.weight:.2f} N)"
    )
    assert gap.max() < LAMBDA_TOL


@pytest.mark.parametrize(
    ("world", "x0"), [(World(), 0.0), (World(Ground.steps([(0.5, 0.02)]), mu=0.8), 0.6)]
)
def test_drop_touches_down_at_the_free_fall_time(robot, world, x0):
    ground = world.ground.height(x0)
    fall = 0.1
    controller = Recorder()
    q0 = np.array([x0, ground + fall, math.pi / 2, 0.0])
    traj = simulate_mujoco(
        robot,
        controller,
        q0,
        np.zeros(4),
        0.5,
        phase="flight",
        world=world,
        stop_after=("touchdown",),
    )
    (touchdown,) = traj.events
    assert controller.events == [touchdown]
    assert touchdown.kind == "touchdown"
    t_fall = math.sqrt(2 * fall / robot.g)
    assert 0.0 <= touchdown.t - t_fall <= 0.5e-3  # the first step with the sphere in the ground
    confirmed = traj.t >= touchdown.t
    assert np.all(traj.phase[confirmed] == "stance") and np.all(traj.phase[~confirmed] == "flight")
    # momentum: the impulse over the debounce window and gravity changed the CoM's momentum
    info = touchdown.info
    rates = (
        robot.com_velocity(info["q_plus"], info["v_plus"]),
        robot.com_velocity(touchdown.q, touchdown.v),
    )
    dp = robot.total_mass * (rates[0][1] - rates[1][1])
    window = info["t_confirmed"] - touchdown.t
    assert info["impulse"][1] - robot.weight * window == pytest.approx(dp, rel=1e-9)
    # the run goes on from where it stopped, in stance
    phase, q, v = traj.final
    assert phase == "stance" and q[1] < ground
    more = simulate_mujoco(robot, controller, q, v, traj.t_end + 0.05, world=world, t0=traj.t_end)
    assert more.events == [] and np.all(more.phase == "stance")
    assert np.abs(more.q[0] - q).max() == 0.0 and np.abs(more.v[0] - v).max() == 0.0


def test_standing_on_a_step_carries_the_weight(robot, theta_eq):
    """On the upper step the ground force is the weight and the foot sinks micrometres."""
    world = World(Ground.steps([(0.5, 0.02)]))
    hold = robot.gravity(np.array([0.0, 0.0, *theta_eq]))[3]  # the elbow torque at rest
    plant = MujocoPlant(robot, world)
    plant.set_state(np.array([0.6, 0.02, *theta_eq]), np.zeros(4), hold)
    for _ in range(200):  # 0.1 s: 25 of the contact's time constants
        mujoco.mj_step(plant.model, plant.data)
    assert plant.contact_force() == pytest.approx([0.0, robot.weight], abs=1e-3 * robot.weight)
    assert 0.0 < 0.02 - plant.data.qpos[1] < 1e-5
    assert plant.fallen() is None
    plant.set_state(np.array([0.6, 0.02, 0.0, 0.0]), np.zeros(4))  # lying: elbow at 0.02 m
    assert plant.fallen() == "elbow"


class Clock(Passive):
    """Records the times it is ticked; its torque is the tick's count [N m]."""

    def __init__(self) -> None:
        self.times: list[float] = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        self.times.append(t)
        return float(len(self.times))


@pytest.mark.parametrize("hold", [None, 7.0])
def test_ticks_on_the_rate_grid_and_a_held_start(robot, theta_eq, hold):
    """Ticks at k / rate whatever t0 is; a start between ticks holds ``hold`` (or ticks)."""
    clock = Clock()
    q0 = np.array([0.0, 1.0, *theta_eq])  # in flight, far from the ground: no phase change
    traj = simulate_mujoco(robot, clock, q0, np.zeros(4), 0.0045, "flight", t0=0.0005, hold=hold)
    expected = [0.0005] * (hold is None) + [0.001, 0.002, 0.003, 0.004]
    np.testing.assert_allclose(clock.times, expected, atol=1e-12)
    held = 1.0 if hold is None else hold
    assert traj.tau[0] == held and traj.tau[1] == (2.0 if hold is None else 1.0)


def test_plant_settings_raise(robot):
    q0 = np.array([0.0, 0.0, math.pi / 2, 0.0])
    with pytest.raises(SimulationError, match="MuJoCo's plant takes no pushes"):
        simulate_mujoco(robot, Passive(), q0, np.zeros(4), 0.1, pushes=[Push(0.05, (1.0, 0.0))])
    with pytest.raises(StateError, match="hold=nan"):
        simulate_mujoco(robot, Passive(), q0, np.zeros(4), 0.1, hold=math.nan)
    with pytest.raises(SimulationError, match="rate=300"):
        simulate_mujoco(robot, Passive(), q0, np.zeros(4), 0.1, rate=300.0)
    with pytest.raises(SimulationError, match="integrator='RK4'"):
        simulate_mujoco(robot, Passive(), q0, np.zeros(4), 0.1, integrator="RK4")
    for dz in (0.1, -0.011):
        with pytest.raises(StateError, match="stance start with the foot"):
            simulate_mujoco(robot, Passive(), q0 + np.array([0.0, dz, 0.0, 0.0]), np.zeros(4), 0.1)


def test_passive_speed_runs_clear_of_the_ground(robot):
    factor, per_step = passive_speed(robot, seconds=0.05, repeats=1)
    assert factor > 0 and per_step > 0
    assert factor * per_step == pytest.approx(1e3, rel=1e-9)  # 1 ms steps
    with pytest.raises(StateError, match="can reach the ground"):
        passive_speed(robot, seconds=1.0, q0=np.array([0.0, 1.0, 1.2, -1.0]))


# ---------------------------------------------------------------- the gait on MuJoCo's plant
GAIT_CYCLES_MUJOCO = 2  # 10 cycles: benchmarks/mujoco_gait.py


def test_nominal_gait_hops_on_mujocos_plant(robot, gait_plan):
    """The plan and the controllers are pinhop's on the default robot; the plant is MuJoCo's
    soft contact. Measured (10 cycles, the benchmark): every cycle ok, no miss, advance
    0.984-0.986 m, lift-off direction +0.21..+0.28 deg and L -1.07..-1.20 % off the plan (on
    pinhop's plant +0.03..+0.04 deg, -0.03..-0.06 %: MuJoCo's elliptic cone still acts on the
    step of the torque release), touchdown theta1 -0.76..-1.08 deg, creep < 4 um per stance."""
    result = run_gait(
        robot, gait_plan, GAIT_CYCLES_MUJOCO, world=World(mu=1.0), simulator=simulate_mujoco
    )
    assert result.ended == "cycles" and len(result.cycles) == GAIT_CYCLES_MUJOCO
    kinds = [e.kind for e in result.trajectory.events]
    assert kinds == ["liftoff", "touchdown"] * GAIT_CYCLES_MUJOCO  # no bounce, no fall
    step = gait_plan.command.step
    for c in result.cycles:
        assert c.outcome == "ok" and c.misses == [], c
        assert abs(c.advance - step) < 0.03 * step, c.advance
        assert abs(c.liftoff_direction_error) < 0.5, c.liftoff_direction_error
        assert abs(c.momentum_error_relative) < 0.02, c.momentum_error_relative
        assert abs(c.touchdown_error[0]) < 1.5 and abs(c.touchdown_error[1]) < 0.2, c
        # the cycle's cone, MuJoCo's forces from its torque step to the debounced lift-off
        # left out (the soft contact lets go over them; measured 0.719 against 1.0 before)
        assert c.friction_ratio_max <= gait_plan.settings.friction_margin, c.friction_ratio_max
    traj = result.trajectory
    for event in result.trajectory.events:  # no tick while a phase change is pending
        pending = traj.tau[(traj.t >= event.t) & (traj.t < event.info["t_confirmed"])]
        assert pending.size == 4 and np.all(pending == pending[0])  # 2 ms: 1 tick skipped
    creep = foot_creep(result.trajectory)
    assert len(creep) == GAIT_CYCLES_MUJOCO + 1
    assert max(c.excursion for c in creep) < 1e-5  # [m]
    forces = stance_forces(robot, result.trajectory)
    worst, rms = forces.gap(robot.weight)
    print(
        f"\nMuJoCo gait, {GAIT_CYCLES_MUJOCO} cycles: L errors "
        f"{[f'{100 * c.momentum_error_relative:+.2f} %' for c in result.cycles]}, touchdown "
        f"errors {[tuple(round(e, 3) for e in c.touchdown_error) for c in result.cycles]} deg;"
        f" MuJoCo lam - Pinocchio lam in stance (100 ms on): max {100 * worst} %, rms "
        f"{100 * rms} % of the weight"
    )
    assert forces.t.size > 0.8 * np.count_nonzero(result.trajectory.phase == "stance")
    assert worst.max() < 0.01  # measured 0.42 % of the weight
