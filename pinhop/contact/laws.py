"""Stance contact (eq. (6)) and the touchdown impact.

Sign convention of the contact force: ``lam = (lam_x, lam_z)`` is the force the ground applies
to the robot at the foot, in world axes, so that the stance dynamics read

    M(q) a + C(q, v) v + G(q) = S tau + J(q)^T lam,    J(q) a + Jdot(q, v) v = 0,

with J the 2x4 Jacobian of the foot position. (The paper writes ``-J^T lam_r``, the force of
the robot on the ground.) Stance needs ``lam_z >= 0`` (unilateral contact) and no slip needs
``|lam_x| <= mu lam_z``; whole-body Newton reads ``m a_com = lam + m g``.

The touchdown is inelastic with no slip (the paper's assumption, section 2.1): an impulse
``Lambda`` at the foot takes the velocity from v- to v+ with

    M (v+ - v-) = J^T Lambda,    J v+ = 0.

It is physical only if it pushes (``Lambda_z >= 0``) and lies in the friction cone.

Two routes to eq. (6): :func:`stance_dynamics` is the general one (Pinocchio's
``forwardDynamics`` on the KKT system, with the foot Jacobian and drift from Pinocchio) and the
reference the tests hold the other to; :class:`PinnedStance` is the fast one of the simulator and
the stance QP, which uses that the foot sits on the planar base (J = [I2 0], Jdot v = 0).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.robot.model import Acrobot

__all__ = [
    "ContactCheck",
    "Impact",
    "StanceDynamics",
    "check_contact_force",
    "foot_drift",
    "foot_jacobian",
    "stance_dynamics",
    "stance_kkt",
    "touchdown_impact",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_IN, _OUT = struct.Struct("4d"), struct.Struct("8d")  # the compiled affine map's I/O


def foot_jacobian(robot: Acrobot, q: np.ndarray) -> np.ndarray:
    """J(q) of eq. (6): Jacobian of the foot position (x, z), 2x4."""
    pin.computeJointJacobians(robot.model, robot.data, robot.check_q(q))
    pin.updateFramePlacements(robot.model, robot.data)
    jac = pin.getFrameJacobian(robot.model, robot.data, robot.foot_frame, _LWA)
    return jac[[0, 2], :].copy()


def foot_drift(robot: Acrobot, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Jdot(q, v) v: the foot's classical acceleration at zero joint acceleration [m/s^2]."""
    pin.forwardKinematics(robot.model, robot.data, robot.check_q(q), robot.check_v(v), np.zeros(4))
    acc = pin.getFrameClassicalAcceleration(robot.model, robot.data, robot.foot_frame, _LWA)
    return acc.linear[[0, 2]].copy()


def stance_kkt(
    mass: np.ndarray, bias: np.ndarray, jac: np.ndarray, drift: np.ndarray, selection: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Eq. (6) as an affine map of the torque, a = a0 + a1 tau and lam = l0 + l1 tau.

    Solves the KKT system [M -J^T; J 0] [a; lam] = [S tau - h; -Jdot v] for tau = 0 and the
    unit torque at once. Returns (a0, a1, l0, l1).
    """
    n = mass.shape[0]
    kkt = np.zeros((n + 2, n + 2))
    kkt[:n, :n] = mass
    kkt[:n, n:] = -jac.T
    kkt[n:, :n] = jac
    rhs = np.zeros((n + 2, 2))
    rhs[:n, 0] = -bias
    rhs[n:, 0] = -drift
    rhs[:n, 1] = selection
    sol = np.linalg.solve(kkt, rhs)
    return sol[:n, 0], sol[:n, 1], sol[n:, 0], sol[n:, 1]


@dataclass(frozen=True)
class StanceDynamics:
    """Solution of eq. (6) at one state.

    Attributes:
        a: generalized acceleration, shape (4,) [m/s^2, rad/s^2].
        lam: contact force of the ground on the robot (lam_x, lam_z) [N].
    """

    a: np.ndarray
    lam: np.ndarray


def stance_dynamics(robot: Acrobot, q: np.ndarray, v: np.ndarray, tau: float) -> StanceDynamics:
    """Accelerations and contact force with the foot pinned (eq. (6)), from Pinocchio.

    Args:
        robot: the acrobot.
        q: configuration (4,), foot on the ground.
        v: velocity (4,), foot at rest.
        tau: elbow torque [N m].
    """
    q = robot.check_q(q)
    v = robot.check_v(v)
    jac = foot_jacobian(robot, q)
    drift = foot_drift(robot, q, v)
    a = pin.forwardDynamics(robot.model, robot.data, q, v, robot.actuation() * tau, jac, drift)
    return StanceDynamics(a=a.copy(), lam=robot.data.lambda_c.copy())


@dataclass(frozen=True)
class ContactCheck:
    """Unilateral and friction margins of a contact force.

    Attributes:
        normal_margin: lam_z [N]; negative means the ground would have to pull.
        friction_margin: mu lam_z - |lam_x| [N]; negative means the foot slips
            (inf for the ideal no-slip contact mu = inf).
        friction_ratio: |lam_x| / lam_z (inf where lam_z <= 0).
    """

    normal_margin: float
    friction_margin: float
    friction_ratio: float

    @property
    def pulls(self) -> bool:
        return self.normal_margin < 0.0

    @property
    def slips(self) -> bool:
        return self.friction_margin < 0.0


def check_contact_force(lam: np.ndarray, mu: float) -> ContactCheck:
    """Margins of a contact force (or impulse) against lam_z >= 0 and |lam_x| <= mu lam_z."""
    lam_x, lam_z = float(lam[0]), float(lam[1])
    friction = math.inf if math.isinf(mu) else mu * lam_z - abs(lam_x)
    ratio = abs(lam_x) / lam_z if lam_z > 0 else math.inf
    return ContactCheck(normal_margin=lam_z, friction_margin=friction, friction_ratio=ratio)


@dataclass(frozen=True)
class Impact:
    """Result of the inelastic no-slip touchdown.

    Attributes:
        v_plus: velocity after the impact (foot at rest), shape (4,).
        impulse: impulse of the ground on the robot (Lambda_x, Lambda_z) [N s].
        energy_loss: kinetic energy lost, T- - T+ >= 0 [J].
        check: margins of the impulse (pulls if Lambda_z < 0, slips if outside the cone).
    """

    v_plus: np.ndarray
    impulse: np.ndarray
    energy_loss: float
    check: ContactCheck


def touchdown_impact(
    robot: Acrobot, q: np.ndarray, v_minus: np.ndarray, mu: float = math.inf
) -> Impact:
    """The inelastic no-slip impact map at touchdown, from Pinocchio's impulse dynamics.

    Args:
        robot: the acrobot.
        q: configuration at touchdown (4,).
        v_minus: velocity just before the impact (4,).
        mu: friction coefficient used to check the impulse (inf: the paper's no-slip contact).
    """
    q = robot.check_q(q)
    v_minus = robot.check_v(v_minus)
    jac = foot_jacobian(robot, q)
    v_plus = pin.impulseDynamics(robot.model, robot.data, q, v_minus, jac, 0.0, 0.0).copy()
    impulse = robot.data.impulse_c.copy()
    loss = robot.kinetic_energy(q, v_minus) - robot.kinetic_energy(q, v_plus)
    return Impact(
        v_plus=v_plus, impulse=impulse, energy_loss=loss, check=check_contact_force(impulse, mu)
    )
