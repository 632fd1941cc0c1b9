"""The model against closed-form two-link physics (paper eqs. (1)-(7)) and finite differences.

The reference formulas (tests/support/two_link_reference.py) are derived by hand for general link
parameters and share no code with pinhop; they are checked with the default robot and with a
non-symmetric parameter set, at seeded random states, to 1e-10 relative.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from two_link_reference import (
    ASYMMETRIC,
    assert_rel,
    ref_angular_momentum,
    ref_bias,
    ref_com,
    ref_com_drift,
    ref_com_jacobian,
    ref_com_velocity,
    ref_gravity,
    ref_K,
    ref_kinetic_energy,
    ref_mass_matrix,
    ref_points,
    ref_potential_energy,
    unit,
)

from pinhop import AcrobotParams, load_acrobot
from pinhop.robot.model import DEFAULT_URDF_PATH

N_STATES = 25
REPO = Path(__file__).resolve().parents[2]


# ---------------------------------------------------------------------- helpers and fixtures
def random_states(seed: int, n: int = N_STATES) -> list[tuple[np.ndarray, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [
        (
            np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-math.pi, math.pi, 2)]),
            rng.uniform(-3, 3, 4),
        )
        for _ in range(n)
    ]


@pytest.fixture(scope="module", params=["default", "asymmetric"])
def robot(request):
    return load_acrobot() if request.param == "default" else load_acrobot(params=ASYMMETRIC)


@pytest.fixture(scope="module")
def states():
    return random_states(seed=20260613)


# ---------------------------------------------------------------------- loading
def test_default_urdf_is_the_shipped_file():
    assert DEFAULT_URDF_PATH.is_file()
    assert DEFAULT_URDF_PATH.read_text() == (REPO / "urdf" / "acrobot.urdf").read_text()


def test_params_read_back_from_urdf_equal_defaults():
    robot = load_acrobot()
    for name, value in asdict(AcrobotParams()).items():
        assert math.isclose(getattr(robot.params, name), value, rel_tol=1e-14), name
    assert robot.total_mass == pytest.approx(2.0, rel=1e-15)
    assert robot.torque_limit == 80.0
    assert robot.model.nq == robot.model.nv == 4


def test_load_paths_give_identical_dynamics(states):
    robots = [
        load_acrobot(),
        load_acrobot(urdf_path=REPO / "urdf" / "acrobot.urdf"),
        load_acrobot(urdf_path=str(REPO / "urdf" / "acrobot.urdf")),
        load_acrobot(params=AcrobotParams()),
    ]
    tau = 1.3
    for q, v in states[:5]:
        ref = robots[0]
        for other in robots[1:]:
            np.testing.assert_allclose(other.mass_matrix(q), ref.mass_matrix(q), rtol=1e-14)
            np.testing.assert_allclose(other.bias(q, v), ref.bias(q, v), rtol=1e-14, atol=1e-14)
            np.testing.assert_allclose(
                other.flight_acceleration(q, v, tau),
                ref.flight_acceleration(q, v, tau),
                rtol=1e-12,
                atol=1e-12,
            )


def test_changed_params_are_read_back():
    robot = load_acrobot(params=ASYMMETRIC)
    for name, value in asdict(ASYMMETRIC).items():
        assert math.isclose(getattr(robot.params, name), value, rel_tol=1e-14), name
    assert robot.total_mass == pytest.approx(ASYMMETRIC.m1 + ASYMMETRIC.m2, rel=1e-15)
    assert robot.torque_limit == ASYMMETRIC.torque_limit
    q = np.array([0.0, 0.0, 1.0, 0.5])
    assert not np.allclose(robot.mass_matrix(q), load_acrobot().mass_matrix(q))


# ---------------------------------------------------------------------- closed form, eqs. (1)-(7)
def test_mass_matrix(robot, states):
    for q, _ in states:
        assert_rel(robot.mass_matrix(q), ref_mass_matrix(robot.params, q), what="M")
        np.testing.assert_array_equal(robot.mass_matrix(q), robot.mass_matrix(q).T)


def test_bias_and_gravity(robot, states):
    for q, v in states:
        assert_rel(robot.bias(q, v), ref_bias(robot.params, q, v), what="bias")
        assert_rel(robot.gravity(q), ref_gravity(robot.params, q), what="G")


def test_bias_does_not_depend_on_base_velocity(robot, states):
    """Galilean invariance: a uniform translation of the whole robot adds no force."""
    for q, v in states[:5]:
        shifted = v + np.array([0.7, -1.1, 0.0, 0.0])
        assert_rel(robot.bias(q, shifted), robot.bias(q, v), what="bias(v + base)")


def test_flight_acceleration_solves_eq4(robot, states):
    """aba agrees with the closed-form M a + bias = S tau."""
    rng = np.random.default_rng(3)
    p = robot.params
    for q, v in states:
        tau = rng.uniform(-5, 5)
        expected = np.linalg.solve(ref_mass_matrix(p, q), tau * np.eye(4)[3] - ref_bias(p, q, v))
        assert_rel(robot.flight_acceleration(q, v, tau), expected, what="aba")


def test_com_and_velocity(robot, states):
    for q, v in states:
        assert_rel(robot.com(q), ref_com(robot.params, q), what="com")
        assert_rel(robot.com_jacobian(q), ref_com_jacobian(robot.params, q), what="J_com")
        assert_rel(robot.com_velocity(q, v), ref_com_velocity(robot.params, q, v), what="v_com")
        assert_rel(robot.com_drift(q, v), ref_com_drift(robot.params, q, v), what="Jdot_com v")


def test_points(robot, states):
    for q, _ in states:
        ref = ref_points(robot.params, q)
        assert_rel(robot.foot_position(q), ref[0], what="foot")
        assert_rel(robot.elbow_position(q), ref[1], what="elbow")
        assert_rel(robot.tip_position(q), ref[2], what="tip")
        assert_rel(robot.points(q), ref, what="points")


def test_angular_momentum_about_com_and_foot(robot, states):
    p = robot.params
    for q, v in states:
        com = ref_com(p, q)
        expected = ref_angular_momentum(p, q, v, about=com)
        assert_rel(robot.angular_momentum(q, v), expected, what="L about CoM")
        k1, k2 = ref_K(p, q)
        assert_rel(expected, k1 * v[2] + k2 * v[3], what="two reference formulas for L")
        about_foot = ref_angular_momentum(p, q, v, about=q[:2])
        assert_rel(robot.angular_momentum_about_foot(q, v), about_foot, what="L about foot")


def test_angular_momentum_sign_is_counter_clockwise(robot):
    """A straight robot spinning counter-clockwise (theta1dot > 0) has L > 0."""
    q = np.array([0.0, 0.0, 0.0, 0.0])
    v = np.array([0.0, 0.0, 1.0, 0.0])
    assert robot.angular_momentum(q, v) > 0
    assert robot.angular_momentum_about_foot(q, v) > robot.angular_momentum(q, v)


def test_K1_K2_eq7(robot, states):
    for q, _ in states:
        k1, k2 = ref_K(robot.params, q)
        assert_rel(robot.K(q), (k1, k2), what="K")
        assert_rel(robot.K1(q), k1, what="K1")
        assert_rel(robot.K2(q), k2, what="K2")
        # K depends on theta2 only (theta1 is cyclic, section 2.4)
        moved = q + np.array([0.3, -0.2, 1.1, 0.0])
        assert_rel(robot.K(moved), (k1, k2), what="K(theta1 moved)")


def test_energies(robot, states):
    for q, v in states:
        assert_rel(robot.kinetic_energy(q, v), ref_kinetic_energy(robot.params, q, v), what="T")
        assert_rel(robot.kinetic_energy(q, v), 0.5 * v @ ref_mass_matrix(robot.params, q) @ v)
        assert_rel(robot.potential_energy(q), ref_potential_energy(robot.params, q), what="V")
        assert_rel(
            robot.energy(q, v),
            ref_kinetic_energy(robot.params, q, v) + ref_potential_energy(robot.params, q),
            what="E",
        )


def test_actuation_is_elbow():
    robot = load_acrobot()
    np.testing.assert_array_equal(robot.actuation(), [0.0, 0.0, 0.0, 1.0])


# ---------------------------------------------------------------------- finite differences
def central_difference(f, q: np.ndarray, v: np.ndarray, eps: float = 1e-5) -> np.ndarray:
    """d/dt f(q + t v) at t = 0 (plain coordinates: q + t v is the exact integration)."""
    return (f(q + eps * v) - f(q - eps * v)) / (2 * eps)


def test_coriolis_matrix(robot, states):
    """Mdot (finite differences) = C + C^T and C v + G = bias."""
    for q, v in states:
        c = robot.coriolis_matrix(q, v)
        mdot = central_difference(robot.mass_matrix, q, v)
        assert_rel(c + c.T, mdot, rtol=1e-8, what="C + C^T vs Mdot")
        assert_rel(c @ v + robot.gravity(q), robot.bias(q, v), what="C v + G")


def test_com_jacobian_and_drift_by_finite_differences(robot, states):
    rng = np.random.default_rng(11)
    for q, v in states:
        jac = robot.com_jacobian(q)
        for k in range(4):
            dq = np.eye(4)[k]
            fd = central_difference(robot.com, q, dq)
            assert np.linalg.norm(jac[:, k] - fd) <= 1e-9 * max(1.0, np.linalg.norm(fd))
        fd_drift = central_difference(robot.com_jacobian, q, v) @ v
        assert_rel(robot.com_drift(q, v), fd_drift, rtol=1e-8, what="Jdot_com v")
        assert_rel(robot.com_velocity(q, v), jac @ v, what="v_com = J v")
        w = rng.normal(size=4)
        assert_rel(robot.com_jacobian(q) @ w, central_difference(robot.com, q, w), rtol=1e-8)


# ---------------------------------------------------------------------- algorithms on the base
# The planar base is PX + PZ + an unaligned revolute; a composite root silently breaks the
# Coriolis matrix, time variations and derivatives (Pinocchio issue #2053, DESIGN.md). Each
# algorithm used downstream is checked here against the closed form or finite differences.
def frame_jacobian(robot, q: np.ndarray, frame: int) -> np.ndarray:
    data = robot.model.createData()
    return pin.computeFrameJacobian(
        robot.model, data, q, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    )


def test_base_is_not_a_composite_joint(robot):
    """PX, PZ and an unaligned revolute about -y, each its own joint (no JointModelComposite)."""
    kinds = [robot.model.joints[k].shortname() for k in range(1, robot.model.njoints)]
    assert kinds == ["JointModelPX", "JointModelPZ", *2 * ["JointModelRevoluteUnaligned"]]
    for k in (3, 4):
        np.testing.assert_array_equal(robot.model.joints[k].extract().axis, [0.0, -1.0, 0.0])


def test_frame_jacobian_time_variation_and_classical_acceleration(robot, states):
    model = robot.model
    data = model.createData()
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    p = robot.params
    for q, v in states:
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacements(model, data)
        pin.forwardKinematics(model, data, q, v, np.zeros(4))
        for frame in (robot.foot_frame, robot.elbow_frame, robot.tip_frame):
            djac = pin.getFrameJacobianTimeVariation(model, data, frame, lwa)
            fd = central_difference(lambda x, f=frame: frame_jacobian(robot, x, f), q, v)
            assert np.linalg.norm(djac - fd) <= 1e-8 * max(1.0, np.linalg.norm(fd))
            accel = pin.getFrameClassicalAcceleration(model, data, frame, lwa).linear
            np.testing.assert_allclose(accel, djac[:3] @ v, rtol=1e-10, atol=1e-10)
        # closed form: at zero joint acceleration, the tip and elbow accelerate centripetally
        tip = pin.getFrameClassicalAcceleration(model, data, robot.tip_frame, lwa).linear
        expected = -p.l1 * v[2] ** 2 * unit(q[2]) - p.l2 * (v[2] + v[3]) ** 2 * unit(q[2] + q[3])
        assert_rel(tip[[0, 2]], expected, what="tip classical acceleration")
        assert abs(tip[1]) < 1e-12


def test_centroidal_map_and_time_variation(robot, states):
    model = robot.model
    data = model.createData()
    p = robot.params
    m = p.m1 + p.m2
    rng = np.random.default_rng(7)
    for q, v in states:
        a = rng.normal(size=4)

        def centroidal_momentum(t: float, q=q, v=v, a=a) -> np.ndarray:
            pin.computeCentroidalMomentum(model, data, q + t * v + 0.5 * t**2 * a, v + t * a)
            return data.hg.vector.copy()

        ag = pin.computeCentroidalMap(model, data, q).copy()
        assert_rel(ag[[0, 2], :], m * ref_com_jacobian(p, q), what="Ag linear rows")
        k1, k2 = ref_K(p, q)
        assert_rel(-ag[4], [0.0, 0.0, k1, k2], what="Ag angular row (about -y)")
        # Measured pitfall (pin 4.1, any model): computeCentroidalMapTimeVariation reads
        # data.vcom[0] without computing it. With the current vcom (centerOfMass(q, v) first)
        # dAg is the time derivative of Ag; on a fresh Data (vcom = 0) only dAg v is right
        # (cf. Pinocchio issue #2093); with a vcom left from another state even dAg v is wrong.
        pin.centerOfMass(model, data, q, v)
        dag = pin.computeCentroidalMapTimeVariation(model, data, q, v).copy()
        fd = central_difference(lambda x: pin.computeCentroidalMap(model, data, x).copy(), q, v)
        assert np.linalg.norm(dag - fd) <= 1e-8 * max(1.0, np.linalg.norm(fd))
        hg_dot = central_difference(lambda t: centroidal_momentum(t[0]), np.zeros(1), np.ones(1))
        assert_rel(ag @ a + dag @ v, hg_dot, rtol=1e-8, what="hg_dot = Ag a + dAg v")


def fd_jacobian(f, x: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian of f at x, column by column."""
    return np.column_stack([central_difference(f, x, e) for e in np.eye(len(x))])


def test_rnea_and_aba_derivatives(robot, states):
    model = robot.model
    data = model.createData()
    p = robot.params
    rng = np.random.default_rng(5)
    for q, v in states[:10]:
        a = rng.normal(size=4)
        tau = pin.rnea(model, data, q, v, a).copy()
        assert_rel(tau, ref_mass_matrix(p, q) @ a + ref_bias(p, q, v), what="rnea")
        dtau_dq, dtau_dv, _ = (x.copy() for x in pin.computeRNEADerivatives(model, data, q, v, a))
        ddq_dq, ddq_dv, _ = (x.copy() for x in pin.computeABADerivatives(model, data, q, v, tau))
        pairs = (
            (
                dtau_dq,
                fd_jacobian(lambda x, v=v, a=a: ref_bias(p, x, v) + ref_mass_matrix(p, x) @ a, q),
            ),
            (dtau_dv, fd_jacobian(lambda x, q=q, a=a: ref_bias(p, q, x), v)),
            (ddq_dq, fd_jacobian(lambda x, v=v, t=tau: pin.aba(model, data, x, v, t).copy(), q)),
            (ddq_dv, fd_jacobian(lambda x, q=q, t=tau: pin.aba(model, data, q, x, t).copy(), v)),
        )
        for analytic, fd in pairs:
            assert np.linalg.norm(analytic - fd) <= 1e-7 * max(1.0, np.linalg.norm(fd))


# ---------------------------------------------------------------------- shared Data
QUANTITIES = {
    "mass_matrix": lambda r, q, v: r.mass_matrix(q),
    "bias": lambda r, q, v: r.bias(q, v),
    "gravity": lambda r, q, v: r.gravity(q),
    "coriolis_matrix": lambda r, q, v: r.coriolis_matrix(q, v),
    "com": lambda r, q, v: r.com(q),
    "com_jacobian": lambda r, q, v: r.com_jacobian(q),
    "com_velocity": lambda r, q, v: r.com_velocity(q, v),
    "com_drift": lambda r, q, v: r.com_drift(q, v),
    "points": lambda r, q, v: r.points(q),
    "foot_position": lambda r, q, v: r.foot_position(q),
    "elbow_position": lambda r, q, v: r.elbow_position(q),
    "tip_position": lambda r, q, v: r.tip_position(q),
    "angular_momentum": lambda r, q, v: r.angular_momentum(q, v),
    "angular_momentum_about_foot": lambda r, q, v: r.angular_momentum_about_foot(q, v),
    "K": lambda r, q, v: r.K(q),
    "kinetic_energy": lambda r, q, v: r.kinetic_energy(q, v),
    "potential_energy": lambda r, q, v: r.potential_energy(q),
    "flight_acceleration": lambda r, q, v: r.flight_acceleration(q, v, 0.7),
}


def test_methods_do_not_depend_on_call_order(states):
    """Every method runs Pinocchio on the one robot.data: no result may depend on what ran
    before it, nor be overwritten by what runs after it."""
    (q, v), (q_other, v_other) = states[0], states[1]
    fresh = load_acrobot()
    expected = {name: f(fresh, q, v) for name, f in QUANTITIES.items()}
    robot = load_acrobot()
    names = list(QUANTITIES)
    rng = np.random.default_rng(2)
    for _ in range(3):
        rng.shuffle(names)
        results = {}
        for name in names:
            results[name] = QUANTITIES[name](robot, q, v)
            for f in QUANTITIES.values():
                f(robot, q_other, v_other)
        for name in names:
            np.testing.assert_allclose(
                results[name], expected[name], rtol=1e-14, atol=1e-14, err_msg=name
            )
