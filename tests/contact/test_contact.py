"""Stance contact (eq. (6)) and the touchdown impact against physics.

Stance: whole-body Newton, the fixed-base acrobot in closed form, the pinned foot, and
Pinocchio's own constrained dynamics. Impact: the KKT solution in closed form, momentum and
energy balances, and constructed touchdowns whose impulse pulls or leaves the friction cone.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from two_link_reference import (
    ASYMMETRIC,
    G,
    assert_rel,
    ref_com_drift,
    ref_com_jacobian,
    ref_com_velocity,
    ref_fixed_base_acceleration,
    ref_impact,
    ref_mass_matrix,
)

from pinhop import load_acrobot
from pinhop.contact.laws import (
    check_contact_force,
    foot_drift,
    foot_jacobian,
    stance_dynamics,
    touchdown_impact,
)
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import StateError

GRAVITY = np.array([0.0, -G])
LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module", params=["default", "asymmetric"])
def robot(request):
    return load_acrobot() if request.param == "default" else load_acrobot(params=ASYMMETRIC)


def stance_states(seed: int, n: int = 30) -> list[tuple[np.ndarray, np.ndarray, float]]:
    """Foot on the ground at rest, random posture, joint rates and torque."""
    rng = np.random.default_rng(seed)
    return [
        (
            np.array([rng.uniform(-2, 2), 0.0, *rng.uniform(-math.pi, math.pi, 2)]),
            np.array([0.0, 0.0, *rng.uniform(-4, 4, 2)]),
            float(rng.uniform(-20, 20)),
        )
        for _ in range(n)
    ]


def pre_impact_states(seed: int, n: int = 200) -> list[tuple[np.ndarray, np.ndarray]]:
    """Foot at the ground, descending, any posture and joint rates."""
    rng = np.random.default_rng(seed)
    return [
        (
            np.array([rng.uniform(-2, 2), 0.0, *rng.uniform(-math.pi, math.pi, 2)]),
            np.array([rng.uniform(-2, 2), -rng.uniform(0.05, 4), *rng.uniform(-5, 5, 2)]),
        )
        for _ in range(n)
    ]


# ---------------------------------------------------------------------- stance, eq. (6)
def test_foot_jacobian_and_drift(robot):
    """With the planar base the foot is the base point: J = [I 0], zero drift."""
    for q, v, _ in stance_states(1, n=5):
        v = v + np.array([0.3, -0.4, 0.0, 0.0])
        np.testing.assert_allclose(foot_jacobian(robot, q), np.eye(2, 4), atol=1e-14)
        np.testing.assert_allclose(foot_drift(robot, q, v), np.zeros(2), atol=1e-12)


def test_contact_force_is_whole_body_newton(robot):
    """lam = m (a_com - g), with a_com from the closed-form CoM kinematics."""
    p = robot.params
    for q, v, tau in stance_states(2):
        sol = stance_dynamics(robot, q, v, tau)
        a_com = ref_com_jacobian(p, q) @ sol.a + ref_com_drift(p, q, v)
        assert_rel(sol.lam, robot.total_mass * (a_com - GRAVITY), rtol=1e-9, what="lam")


def test_pinned_foot_is_the_fixed_base_acrobot(robot):
    p = robot.params
    for q, v, tau in stance_states(3):
        sol = stance_dynamics(robot, q, v, tau)
        assert np.linalg.norm(sol.a[:2]) <= 1e-12 * np.linalg.norm(sol.a)
        expected = ref_fixed_base_acceleration(p, q, v, tau)
        assert_rel(sol.a[2:], expected, what="fixed-base acrobot accelerations")


def test_foot_acceleration_is_zero(robot):
    model, data = robot.model, robot.model.createData()
    for q, v, tau in stance_states(4):
        sol = stance_dynamics(robot, q, v, tau)
        pin.forwardKinematics(model, data, q, v, sol.a)
        foot = pin.getFrameClassicalAcceleration(model, data, robot.foot_frame, LWA).linear
        elbow = pin.getFrameClassicalAcceleration(model, data, robot.elbow_frame, LWA).linear
        assert np.linalg.norm(foot) <= 1e-12 * max(1.0, np.linalg.norm(elbow))


def test_upright_at_rest_carries_the_weight(robot):
    """Straight and upright (theta1 = 90 deg, theta2 = 0), no torque: lam = (0, m g), a = 0."""
    q = np.array([0.3, 0.0, math.pi / 2, 0.0])
    sol = stance_dynamics(robot, q, np.zeros(4), 0.0)
    np.testing.assert_allclose(sol.a, np.zeros(4), atol=1e-12)
    np.testing.assert_allclose(sol.lam, [0.0, robot.total_mass * G], rtol=1e-12, atol=1e-12)


def test_agrees_with_pinocchio_constraint_dynamics(robot):
    """pin.constraintDynamics with a CONTACT_3D, LOCAL_WORLD_ALIGNED foot contact. Its
    out-of-plane row is degenerate: a small proximal mu makes it exact (DESIGN.md)."""
    model = robot.model
    data = model.createData()  # its own Data: never mixed with the explicit-J API
    foot = model.frames[robot.foot_frame]
    contact = pin.RigidConstraintModel(
        pin.ContactType.CONTACT_3D, model, foot.parentJoint, foot.placement, LWA
    )
    models, datas = [contact], [contact.createData()]
    pin.initConstraintDynamics(model, data, models, datas)
    prox = pin.ProximalSettings(1e-14, 1e-10, 20)
    for q, v, tau in stance_states(5):
        a = pin.constraintDynamics(model, data, q, v, tau * robot.actuation(), models, datas, prox)
        lam3 = data.lambda_c.copy()
        sol = stance_dynamics(robot, q, v, tau)
        assert_rel(a, sol.a, rtol=1e-9, what="constraintDynamics a")
        assert_rel(lam3[[0, 2]], sol.lam, rtol=1e-9, what="constraintDynamics lam")
        assert abs(lam3[1]) <= 1e-9 * np.linalg.norm(sol.lam)


def test_pinned_fast_path_matches_pinocchio_forward_dynamics(robot):
    """PinnedStance (crba + nle, 2x2 solve; and ABA on the fixed-base arm) against
    pin.forwardDynamics on the KKT system, 200 seeded states (any posture, joint rates up to
    6 rad/s, torques up to the limit), to 1e-12 relative to the size of each quantity; the
    affine maps against two general solves."""
    kernel = PinnedStance(robot)
    rng = np.random.default_rng(17)
    limit = robot.torque_limit
    for _ in range(200):
        q = np.array([rng.uniform(-2, 2), 0.0, *rng.uniform(-math.pi, math.pi, 2)])
        v = np.array([0.0, 0.0, *rng.uniform(-6, 6, 2)])
        tau = float(rng.uniform(-limit, limit))
        jac, drift = foot_jacobian(robot, q), foot_drift(robot, q, v)
        a = pin.forwardDynamics(robot.model, robot.data, q, v, robot.actuation() * tau, jac, drift)
        lam = robot.data.lambda_c.copy()
        fast = kernel.dynamics(q, v, tau)
        assert_rel(fast.a, a, rtol=1e-12, what="pinned fast path a")
        assert_rel(fast.lam, lam, rtol=1e-12, what="pinned fast path lam")
        assert fast.a[0] == 0.0 and fast.a[1] == 0.0
        a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = kernel.affine(q, v)
        s0, s1 = stance_dynamics(robot, q, v, 0.0), stance_dynamics(robot, q, v, 1.0)
        assert_rel(np.array([a0_1, a0_2]), s0.a[2:], rtol=1e-12, what="a0")
        assert_rel(np.array([b_1, b_2]), s1.a[2:] - s0.a[2:], rtol=1e-11, what="a1")
        assert_rel(np.array([l0_x, l0_z]), s0.lam, rtol=1e-12, what="l0")
        assert_rel(np.array([l1_x, l1_z]), s1.lam - s0.lam, rtol=1e-11, what="l1")
        arm = kernel.accelerations(q[2:].copy(), v[2:].copy(), np.array([0.0, tau]))
        assert_rel(arm, a[2:], rtol=1e-12, what="fixed-base arm ABA")


def test_pinned_fast_path_checks_its_inputs(robot):
    with pytest.raises(StateError, match=r"q\.shape"):
        PinnedStance(robot).dynamics(np.zeros(3), np.zeros(4), 0.0)


def test_check_contact_force_margins():
    ok = check_contact_force(np.array([3.0, 10.0]), mu=0.5)
    assert ok.normal_margin == 10.0
    assert ok.friction_margin == pytest.approx(2.0)
    assert ok.friction_ratio == pytest.approx(0.3)
    assert not ok.pulls and not ok.slips

    slip = check_contact_force(np.array([-6.0, 10.0]), mu=0.5)
    assert slip.friction_margin == pytest.approx(-1.0)
    assert slip.friction_ratio == pytest.approx(0.6)
    assert slip.slips and not slip.pulls

    pull = check_contact_force(np.array([1.0, -2.0]), mu=0.5)
    assert pull.normal_margin == -2.0
    assert pull.pulls and pull.slips
    assert pull.friction_ratio == math.inf

    ideal = check_contact_force(np.array([100.0, 1e-3]), mu=math.inf)
    assert ideal.friction_margin == math.inf and not ideal.slips
    assert ideal.friction_ratio == pytest.approx(1e5)

    boundary = check_contact_force(np.array([5.0, 10.0]), mu=0.5)
    assert boundary.friction_margin == 0.0 and not boundary.slips


def test_stance_lam_flags_pulling_and_slipping(robot):
    """A violent swing makes the ground pull; a strong torque asks for more than mu = 0.1."""
    q = np.array([0.0, 0.0, math.radians(120), math.radians(30)])
    fling = stance_dynamics(robot, q, np.array([0.0, 0.0, -9.0, 0.0]), 0.0)
    assert check_contact_force(fling.lam, mu=1.0).pulls
    push = stance_dynamics(robot, q, np.zeros(4), robot.torque_limit)
    check = check_contact_force(push.lam, mu=0.1)
    assert check.slips
    assert check.friction_margin == pytest.approx(0.1 * push.lam[1] - abs(push.lam[0]))


# ---------------------------------------------------------------------- touchdown impact
@pytest.fixture(scope="module")
def impacts(robot):
    states = pre_impact_states(seed=6)
    return [(q, v, touchdown_impact(robot, q, v)) for q, v in states]


def test_impact_matches_closed_form(robot, impacts):
    for q, v_minus, imp in impacts:
        v_plus, impulse = ref_impact(robot.params, q, v_minus)
        assert_rel(imp.v_plus, v_plus, what="v+")
        assert_rel(imp.impulse, impulse, what="impulse")


def test_post_impact_foot_at_rest(robot, impacts):
    for q, v_minus, imp in impacts:
        foot_velocity = foot_jacobian(robot, q) @ imp.v_plus
        assert np.linalg.norm(foot_velocity) <= 1e-12 * np.linalg.norm(v_minus)


def test_impulse_is_momentum_change(robot, impacts):
    p = robot.params
    for q, v_minus, imp in impacts:
        dv_com = ref_com_velocity(p, q, imp.v_plus) - ref_com_velocity(p, q, v_minus)
        assert_rel(imp.impulse, robot.total_mass * dv_com, what="impulse = m dv_com")


def test_impact_loses_kinetic_energy(robot, impacts):
    """200 random touchdowns: T- - T+ >= 0, and it equals 1/2 dv^T M dv (inelastic impact)."""
    assert len(impacts) == 200
    for q, v_minus, imp in impacts:
        assert imp.energy_loss >= 0.0
        dv = v_minus - imp.v_plus
        assert_rel(imp.energy_loss, 0.5 * dv @ ref_mass_matrix(robot.params, q) @ dv, rtol=1e-9)


def test_impact_conserves_angular_momentum_about_foot(robot, impacts):
    for q, v_minus, imp in impacts:
        before = robot.angular_momentum_about_foot(q, v_minus)
        after = robot.angular_momentum_about_foot(q, imp.v_plus)
        assert abs(after - before) <= 1e-10 * max(1.0, abs(before))


def test_upright_vertical_drop_ends_at_rest(robot):
    v0 = 2.5
    q = np.array([0.0, 0.0, math.pi / 2, 0.0])
    imp = touchdown_impact(robot, q, np.array([0.0, -v0, 0.0, 0.0]), mu=0.5)
    np.testing.assert_allclose(imp.v_plus, np.zeros(4), atol=1e-12)
    np.testing.assert_allclose(imp.impulse, [0.0, robot.total_mass * v0], rtol=1e-12, atol=1e-12)
    assert imp.energy_loss == pytest.approx(0.5 * robot.total_mass * v0**2, rel=1e-12)
    assert not imp.check.pulls and not imp.check.slips


def foot_velocity_for_impulse(robot, q: np.ndarray, impulse: np.ndarray) -> np.ndarray:
    """The pre-impact foot velocity whose no-slip impact has this impulse: the foot velocity
    jumps by J M^-1 J^T Lambda to zero, so v_foot- = -J M^-1 J^T Lambda."""
    inv_mass = np.linalg.inv(ref_mass_matrix(robot.params, q))
    return -inv_mass[:2, :2] @ impulse


def test_pulling_impulse_is_flagged(robot):
    """A foot that descends slowly while sweeping sideways: the impulse that stops it pulls."""
    q = np.array([0.0, 0.0, math.radians(150), math.radians(40)])
    coupling = np.linalg.inv(ref_mass_matrix(robot.params, q))[:2, :2]
    assert abs(coupling[1, 0]) > 0.05 * coupling[1, 1]
    # Lambda_z < 0 with Lambda_x chosen so that the foot still moves down
    impulse = np.array(
        [math.copysign(1.0, coupling[1, 0]), -0.5 * abs(coupling[1, 0]) / coupling[1, 1]]
    )
    v_minus = np.array([*foot_velocity_for_impulse(robot, q, impulse), 0.8, -1.5])
    assert v_minus[1] < 0
    imp = touchdown_impact(robot, q, v_minus, mu=1.0)
    assert_rel(imp.impulse, impulse, what="constructed impulse")
    assert imp.check.pulls
    assert imp.check.normal_margin == pytest.approx(impulse[1], rel=1e-10)


def test_impulse_outside_the_cone_is_flagged(robot):
    q = np.array([0.0, 0.0, math.radians(120), math.radians(30)])
    coupling = np.linalg.inv(ref_mass_matrix(robot.params, q))[:2, :2]
    impulse = np.array([2.0 * math.copysign(1.0, coupling[1, 0]), 1.0])
    v_minus = np.array([*foot_velocity_for_impulse(robot, q, impulse), -0.4, 2.0])
    assert v_minus[1] < 0
    imp = touchdown_impact(robot, q, v_minus, mu=0.5)
    assert_rel(imp.impulse, impulse, what="constructed impulse")
    assert imp.check.slips and not imp.check.pulls
    assert imp.check.friction_ratio == pytest.approx(2.0, rel=1e-10)
    assert imp.check.friction_margin == pytest.approx(0.5 * 1.0 - 2.0, rel=1e-10)
    assert not touchdown_impact(robot, q, v_minus).check.slips  # mu = inf: the paper's contact
