"""Closed-form two-link physics, derived by hand, as the tests' independent reference.

A general two-link planar chain on a free foot (x, z): link 1 at the absolute angle theta1,
link 2 at theta1 + theta2, both counter-clockwise (shared/DESIGN.md). Link i has mass m_i,
length l_i, its CoM at c_i along the link from its proximal joint, and inertia I_i about its
CoM. Nothing here calls Pinocchio or pinhop's dynamics; only the parameter record is shared.
The relative-error assertion the tests share is here too.
"""

from __future__ import annotations

import math

import numpy as np

from pinhop import AcrobotParams

G = 9.81
RTOL = 1e-10

# A non-symmetric robot: unequal masses, lengths, CoM offsets and inertias.
ASYMMETRIC = AcrobotParams(
    m1=1.7, m2=0.6, l1=0.8, l2=1.3, c1=0.35, c2=0.9, I1=0.11, I2=0.07, torque_limit=12.0
)


def cross(a: np.ndarray, b: np.ndarray) -> float:
    """z-component of a planar cross product in the x-z plane, counter-clockwise positive."""
    return float(a[0] * b[1] - a[1] * b[0])


def unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def normal(angle: float) -> np.ndarray:
    return np.array([-math.sin(angle), math.cos(angle)])


def link_coms(p: AcrobotParams, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    foot, t1, t12 = q[:2], q[2], q[2] + q[3]
    return foot + p.c1 * unit(t1), foot + p.l1 * unit(t1) + p.c2 * unit(t12)


def link_com_velocities(
    p: AcrobotParams, q: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    t1, t12, w1, w12 = q[2], q[2] + q[3], v[2], v[2] + v[3]
    vc1 = v[:2] + p.c1 * w1 * normal(t1)
    vc2 = v[:2] + p.l1 * w1 * normal(t1) + p.c2 * w12 * normal(t12)
    return vc1, vc2


def ref_mass_matrix(p: AcrobotParams, q: np.ndarray) -> np.ndarray:
    s1, c1 = math.sin(q[2]), math.cos(q[2])
    s12, c12 = math.sin(q[2] + q[3]), math.cos(q[2] + q[3])
    cos2 = math.cos(q[3])
    a = p.m1 * p.c1 + p.m2 * p.l1
    b = p.m2 * p.c2
    m = p.m1 + p.m2
    m33 = p.m1 * p.c1**2 + p.I1 + p.m2 * (p.l1**2 + p.c2**2 + 2 * p.l1 * p.c2 * cos2) + p.I2
    m34 = p.m2 * (p.c2**2 + p.l1 * p.c2 * cos2) + p.I2
    m44 = p.m2 * p.c2**2 + p.I2
    return np.array(
        [
            [m, 0.0, -a * s1 - b * s12, -b * s12],
            [0.0, m, a * c1 + b * c12, b * c12],
            [-a * s1 - b * s12, a * c1 + b * c12, m33, m34],
            [-b * s12, b * c12, m34, m44],
        ]
    )


def ref_gravity(p: AcrobotParams, q: np.ndarray) -> np.ndarray:
    a = p.m1 * p.c1 + p.m2 * p.l1
    b = p.m2 * p.c2
    c1, c12 = math.cos(q[2]), math.cos(q[2] + q[3])
    return G * np.array([0.0, p.m1 + p.m2, a * c1 + b * c12, b * c12])


def ref_bias(p: AcrobotParams, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """C(q, v) v + G(q): centripetal terms of the link CoMs, Coriolis terms of the joints."""
    a = p.m1 * p.c1 + p.m2 * p.l1
    b = p.m2 * p.c2
    t1, t12 = q[2], q[2] + q[3]
    w1, w2, w12 = v[2], v[3], v[2] + v[3]
    h = p.m2 * p.l1 * p.c2 * math.sin(q[3])
    velocity_terms = np.array(
        [
            -a * math.cos(t1) * w1**2 - b * math.cos(t12) * w12**2,
            -a * math.sin(t1) * w1**2 - b * math.sin(t12) * w12**2,
            -h * (2 * w1 * w2 + w2**2),
            h * w1**2,
        ]
    )
    return velocity_terms + ref_gravity(p, q)


def ref_com(p: AcrobotParams, q: np.ndarray) -> np.ndarray:
    r1, r2 = link_coms(p, q)
    return (p.m1 * r1 + p.m2 * r2) / (p.m1 + p.m2)


def ref_com_jacobian(p: AcrobotParams, q: np.ndarray) -> np.ndarray:
    m = p.m1 + p.m2
    a = (p.m1 * p.c1 + p.m2 * p.l1) / m
    b = p.m2 * p.c2 / m
    n1, n12 = normal(q[2]), normal(q[2] + q[3])
    return np.column_stack([[1.0, 0.0], [0.0, 1.0], a * n1 + b * n12, b * n12])


def ref_com_velocity(p: AcrobotParams, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    vc1, vc2 = link_com_velocities(p, q, v)
    return (p.m1 * vc1 + p.m2 * vc2) / (p.m1 + p.m2)


def ref_com_drift(p: AcrobotParams, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """CoM acceleration at zero joint acceleration: the links' centripetal accelerations."""
    m = p.m1 + p.m2
    a = (p.m1 * p.c1 + p.m2 * p.l1) / m
    b = p.m2 * p.c2 / m
    return -a * v[2] ** 2 * unit(q[2]) - b * (v[2] + v[3]) ** 2 * unit(q[2] + q[3])


def ref_points(p: AcrobotParams, q: np.ndarray) -> np.ndarray:
    elbow = q[:2] + p.l1 * unit(q[2])
    return np.array([q[:2], elbow, elbow + p.l2 * unit(q[2] + q[3])])


def ref_angular_momentum(
    p: AcrobotParams, q: np.ndarray, v: np.ndarray, about: np.ndarray
) -> float:
    """Sum over the links of spin plus moment of momentum about a point (ccw +)."""
    r1, r2 = link_coms(p, q)
    vc1, vc2 = link_com_velocities(p, q, v)
    spin = p.I1 * v[2] + p.I2 * (v[2] + v[3])
    return spin + p.m1 * cross(r1 - about, vc1) + p.m2 * cross(r2 - about, vc2)


def ref_K(p: AcrobotParams, q: np.ndarray) -> tuple[float, float]:
    """(K1, K2) of eq. (7) from the two-body reduced mass mu = m1 m2 / (m1 + m2)."""
    mu = p.m1 * p.m2 / (p.m1 + p.m2)
    d = p.l1 - p.c1
    cos2 = math.cos(q[3])
    k1 = p.I1 + p.I2 + mu * (d**2 + p.c2**2 + 2 * d * p.c2 * cos2)
    k2 = p.I2 + mu * (p.c2**2 + d * p.c2 * cos2)
    return k1, k2


def ref_kinetic_energy(p: AcrobotParams, q: np.ndarray, v: np.ndarray) -> float:
    vc1, vc2 = link_com_velocities(p, q, v)
    return 0.5 * (
        p.m1 * vc1 @ vc1 + p.m2 * vc2 @ vc2 + p.I1 * v[2] ** 2 + p.I2 * (v[2] + v[3]) ** 2
    )


def ref_potential_energy(p: AcrobotParams, q: np.ndarray) -> float:
    r1, r2 = link_coms(p, q)
    return G * (p.m1 * r1[1] + p.m2 * r2[1])


def ref_fixed_base_acceleration(p: AcrobotParams, q: np.ndarray, v: np.ndarray, tau: float):
    """(theta1ddot, theta2ddot) of the fixed-base acrobot, eq. (1): M_theta a + h = (0, tau)."""
    mass = ref_mass_matrix(p, q)[2:, 2:]
    return np.linalg.solve(mass, np.array([0.0, tau]) - ref_bias(p, q, v)[2:])


def ref_impact(p: AcrobotParams, q: np.ndarray, v_minus: np.ndarray):
    """Inelastic no-slip impact at the foot: M (v+ - v-) = J^T Lambda, J v+ = 0, J = [I 0].

    Returns:
        (v_plus, Lambda) from the KKT system.
    """
    jac = np.hstack([np.eye(2), np.zeros((2, 2))])
    kkt = np.block([[ref_mass_matrix(p, q), -jac.T], [jac, np.zeros((2, 2))]])
    rhs = np.concatenate([ref_mass_matrix(p, q) @ v_minus, np.zeros(2)])
    sol = np.linalg.solve(kkt, rhs)
    return sol[:4], sol[4:]


def assert_rel(actual, expected, rtol: float = RTOL, what: str = "") -> float:
    """Assert ||actual - expected|| <= rtol ||expected||; return the relative error."""
    actual, expected = np.atleast_1d(actual), np.atleast_1d(expected)
    scale = np.linalg.norm(expected)
    assert scale > 0, f"{what}: reference is zero, pick another state"
    err = float(np.linalg.norm(actual - expected) / scale)
    assert err <= rtol, f"{what}: relative error {err:.3e} > {rtol:.1e}"
    return err
