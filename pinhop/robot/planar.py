"""The two-link acrobot's inertial combinations in closed form (section 2): their one home.

Every module that evaluates the planar two-link formulas on floats (the closed form of
:mod:`pinhop.robot.symbolic` and the compiled kernels built from it, the identification's base
parameters, the retouch predictor, the landing clock) takes these combinations of
:class:`pinhop.robot.model.AcrobotParams` from here; Pinocchio's model (:class:`Acrobot`) is
the reference they are held to (``tests/test_model.py``, ``tests/test_plan_symbolic.py``).
With e(phi) = (cos phi, sin phi), th12 = theta1 + theta2 and m = m1 + m2:

- first moments about the foot and the elbow: e1 = m1 c1 + m2 l1, e2 = m2 c2;
- CoM coefficients: the CoM is the foot plus alpha1 e(theta1) + alpha2 e(th12), alpha1 = e1 / m
  and alpha2 = e2 / m (the "CoM offset" of the stance and flight formulas);
- stance inertia: the pinned robot's mass matrix is M_s = [[a + 2 b cos theta2, d + b cos
  theta2], [., d]] with a = I1 + I2 + m1 c1^2 + m2 (l1^2 + c2^2), b = m2 l1 c2 and
  d = I2 + m2 c2^2;
- flight inertia, K1/K2 of eq. (7): about the CoM the robot is two bodies with the reduced mass
  mu = m1 m2 / m on the arms A = l1 - c1 and B = c2, so L = K1 theta1dot + K2 theta2dot with
  K1 = k11 + 2 beta cos theta2, K2 = k22 + beta cos theta2, k11 = I1 + I2 + mu (A^2 + B^2),
  k22 = I2 + mu B^2 and beta = mu A B; the flight's mass matrix is [[K1, K2], [K2, k22]].

Each is evaluated in one fixed order of floating-point operations, so that every user gets the
same bits.
"""

from __future__ import annotations

from pinhop.robot.model import AcrobotParams

__all__ = ["com_coefficients", "first_moments", "flight_inertia", "stance_inertia"]


def first_moments(p: AcrobotParams) -> tuple[float, float]:
    """(e1, e2) = (m1 c1 + m2 l1, m2 c2): the links' first moments about the foot and the
    elbow [kg m] (module docstring)."""
    return p.m1 * p.c1 + p.m2 * p.l1, p.m2 * p.c2


def com_coefficients(p: AcrobotParams) -> tuple[float, float]:
    """(alpha1, alpha2) = ((m1 c1 + m2 l1) / m, m2 c2 / m) [m]: the CoM is the foot plus
    alpha1 e(theta1) + alpha2 e(theta1 + theta2) (module docstring)."""
    m = p.m1 + p.m2
    e1, e2 = first_moments(p)
    return e1 / m, e2 / m


def stance_inertia(p: AcrobotParams) -> tuple[float, float, float]:
    """(a, b, d) of the pinned robot's mass matrix [[a + 2 b cos theta2, d + b cos theta2],
    [., d]] [kg m^2] (module docstring)."""
    a = p.I1 + p.I2 + p.m1 * p.c1**2 + p.m2 * (p.l1**2 + p.c2**2)
    return a, p.m2 * p.l1 * p.c2, p.I2 + p.m2 * p.c2**2


def flight_inertia(p: AcrobotParams) -> tuple[float, float, float]:
    """(k11, k22, beta) [kg m^2] of K1 = k11 + 2 beta cos theta2 and K2 = k22 + beta cos theta2
    (eq. (7); module docstring): the flight's mass matrix is [[K1, K2], [K2, k22]]."""
    m = p.m1 + p.m2
    reduced, arm_a, arm_b = p.m1 * p.m2 / m, p.l1 - p.c1, p.c2
    k11 = p.I1 + p.I2 + reduced * (arm_a**2 + arm_b**2)
    return k11, p.I2 + reduced * arm_b**2, reduced * arm_a * arm_b
