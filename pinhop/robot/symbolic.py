"""The planar acrobot in closed form, as CasADi functions for the cycle optimiser.

The optimiser needs exact first and second derivatives of the dynamics, which Pinocchio's
Python wheel does not give to CasADi (no ``pinocchio.casadi`` in the PyPI build). This module
writes the same two-link model from its parameters (read back from the URDF by
:class:`pinhop.robot.model.Acrobot`; a, b, d, e1, e2, the CoM coefficients and K1/K2's from
:mod:`pinhop.robot.planar`), with the conventions of DESIGN.md: theta1 absolute from +x, theta2
relative, both counter-clockwise; e(phi) = (cos phi, sin phi), e_perp = (-sin, cos).
``tests/robot/test_symbolic.py`` holds every function to Pinocchio (mass matrices, bias, lam,
the flight accelerations, the impact map) within 1e-10 on random states; the simulation stays
Pinocchio's.

- Stance, eq. (6) with the foot pinned (the fixed-base acrobot): with
  a = I1 + I2 + m1 c1^2 + m2 (l1^2 + c2^2), b = m2 l1 c2, d = I2 + m2 c2^2,
  M_s = [[a + 2 b cos th2, d + b cos th2], [d + b cos th2, d]],
  h_s = (-b sin th2 (2 th1' th2' + th2'^2) + g ((m1 c1 + m2 l1) cos th1 + m2 c2 cos th12),
         b sin th2 th1'^2 + g m2 c2 cos th12),
  and the ground's force from Newton for the whole body, lam = m (a_com + (0, g)).
- Flight, eqs. (4) and (7): about the CoM the robot is the two bodies with the reduced mass
  mu = m1 m2 / m on r = (l1 - c1) e1 + c2 e12: M_f = [[I1 + I2 + mu (A^2 + B^2 + 2 A B cos th2),
  I2 + mu (B^2 + A B cos th2)], [., I2 + mu B^2]] with A = l1 - c1, B = c2 (its first row is
  (K1, K2) of eq. (7)), h_f = mu A B sin th2 (-(2 th1' th2' + th2'^2), th1'^2), no gravity;
  the CoM moves on its parabola.
- Touchdown (inelastic, no slip): the impulse acts at the foot, so the momentum rows of theta
  are conserved, M_s th'+ = M_s th'- + m J^T v_foot- (J the Jacobian of the CoM offset from the
  foot), and Lambda = m (v_com+ - v_com-).
"""

from __future__ import annotations

from dataclasses import astuple

import casadi as ca

from pinhop.robot.model import Acrobot
from pinhop.robot.planar import com_coefficients, first_moments, flight_inertia, stance_inertia

__all__ = ["SymbolicAcrobot"]

# (m11, m12, m22) of a symmetric 2x2 mass matrix; an entry that does not depend on theta2
# is a float
_Mass2 = tuple[ca.SX | float, ca.SX | float, ca.SX | float]


def _e(phi: ca.SX) -> ca.SX:
    return ca.vertcat(ca.cos(phi), ca.sin(phi))


def _perp(phi: ca.SX) -> ca.SX:
    return ca.vertcat(-ca.sin(phi), ca.cos(phi))


def _solve2(m: _Mass2, r: ca.SX) -> ca.SX:
    """[[m11, m12], [m12, m22]]^-1 r, by the adjugate."""
    m11, m12, m22 = m
    det = m11 * m22 - m12 * m12
    return ca.vertcat(m22 * r[0] - m12 * r[1], m11 * r[1] - m12 * r[0]) / det


class SymbolicAcrobot:
    """CasADi functions of the acrobot's dynamics, built once per robot.

    Every function takes column vectors: ``th`` = (theta1, theta2), ``dth`` their rates,
    ``tau`` the elbow torque [N m].

    Attributes:
        stance: (th, dth, tau) -> (th_ddot (2,), lam (2,)) with the foot pinned.
        flight: (th, dth, tau) -> th_ddot (2,) of the free robot.
        stance_mass, flight_mass: th -> the 2x2 mass matrices M_s and M_f.
        com_offset: th -> CoM minus foot (2,) [m].
        com_offset_rate: (th, dth) -> its time derivative (2,) [m/s].
        com_offset_accel: (th, dth, th_ddot) -> its second derivative (2,) [m/s^2].
        points: th -> elbow and tip minus foot (4,) = (xe, ze, xt, zt) [m].
        impact: (th, v_minus (4,)) -> (dth_plus (2,), Lambda (2,)).
        total_mass: m1 + m2 [kg]; g: gravity [m/s^2].
        key: the robot's parameters and g (equal keys, equal functions).
    """

    def __init__(self, robot: Acrobot) -> None:
        p = robot.params
        l1, l2, g = p.l1, p.l2, robot.g
        m = p.m1 + p.m2
        self.total_mass, self.g = m, g
        self.key: tuple[object, ...] = (*astuple(p), g)
        th, dth, ddth = ca.SX.sym("th", 2), ca.SX.sym("dth", 2), ca.SX.sym("ddth", 2)
        tau = ca.SX.sym("tau")
        t1, t12 = th[0], th[0] + th[1]
        w1, w12 = dth[0], dth[0] + dth[1]
        cos2, sin2 = ca.cos(th[1]), ca.sin(th[1])

        a, b, d = stance_inertia(p)
        e1, e2 = first_moments(p)
        stance_mass = (a + 2 * b * cos2, d + b * cos2, d)
        stance_bias = ca.vertcat(
            -b * sin2 * (2 * dth[0] * dth[1] + dth[1] ** 2)
            + g * (e1 * ca.cos(t1) + e2 * ca.cos(t12)),
            # (g m2) c2, not g e2: the order of the floating-point products the kernels have
            b * sin2 * dth[0] ** 2 + g * p.m2 * p.c2 * ca.cos(t12),
        )
        act = ca.vertcat(0, tau)
        alpha1, alpha2 = com_coefficients(p)
        offset = alpha1 * _e(t1) + alpha2 * _e(t12)
        jac = ca.horzcat(alpha1 * _perp(t1) + alpha2 * _perp(t12), alpha2 * _perp(t12))
        offset_rate = jac @ dth

        def offset_accel(acc: ca.SX) -> ca.SX:
            return alpha1 * (acc[0] * _perp(t1) - w1**2 * _e(t1)) + alpha2 * (
                (acc[0] + acc[1]) * _perp(t12) - w12**2 * _e(t12)
            )

        stance_acc = _solve2(stance_mass, act - stance_bias)
        lam = m * (offset_accel(stance_acc) + ca.vertcat(0, g))
        self.stance = ca.Function("stance", [th, dth, tau], [stance_acc, lam])
        self.stance_mass = ca.Function("stance_mass", [th], [_matrix(stance_mass)])
        self.stance_bias = ca.Function("stance_bias", [th, dth], [stance_bias])

        k11, k22, beta = flight_inertia(p)
        flight_mass = (k11 + 2 * beta * cos2, k22 + beta * cos2, k22)
        flight_bias = beta * sin2 * ca.vertcat(-(2 * dth[0] * dth[1] + dth[1] ** 2), dth[0] ** 2)
        self.flight = ca.Function(
            "flight", [th, dth, tau], [_solve2(flight_mass, act - flight_bias)]
        )
        self.flight_mass = ca.Function("flight_mass", [th], [_matrix(flight_mass)])

        self.com_offset = ca.Function("com_offset", [th], [offset])
        self.com_offset_rate = ca.Function("com_offset_rate", [th, dth], [offset_rate])
        self.com_offset_accel = ca.Function(
            "com_offset_accel", [th, dth, ddth], [offset_accel(ddth)]
        )
        elbow = l1 * _e(t1)
        self.points = ca.Function("points", [th], [ca.vertcat(elbow, elbow + l2 * _e(t12))])

        v_minus = ca.SX.sym("v_minus", 4)
        v_foot, dth_minus = v_minus[:2], v_minus[2:]
        momentum = _matrix(stance_mass) @ dth_minus + m * jac.T @ v_foot
        dth_plus = _solve2(stance_mass, momentum)
        impulse = m * (jac @ dth_plus - (v_foot + jac @ dth_minus))
        self.impact = ca.Function("impact", [th, v_minus], [dth_plus, impulse])


def _matrix(m: _Mass2) -> ca.SX:
    return ca.vertcat(ca.horzcat(m[0], m[1]), ca.horzcat(m[1], m[2]))
