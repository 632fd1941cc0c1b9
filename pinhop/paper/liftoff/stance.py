"""The stance terms of the lift-off output h_lo (section 3): h_lo, its Lie derivatives, the
output-zeroing torque (11) and the contact force and accelerations affine in the torque, at one
stance state (used by the planner's zero dynamics and by the controller's shaping).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.contact.pinned import pinned_affine
from pinhop.robot.model import Acrobot

__all__ = ["StanceTerms", "stance_terms"]
_ZERO4 = np.zeros(4)


@dataclass(frozen=True)
class StanceTerms:
    """h_lo and its Lie derivatives in stance, with the contact force, at one state.

    Attributes:
        h: h_lo = phi(theta, d) - phi_d [rad].
        h_dot: L_f h_lo [rad/s].
        zeroing: c_lo = -L_f^2 h_lo / L_g L_f h_lo of (11) [N m].
        decoupling: L_g L_f h_lo [rad/(s^2 N m)].
        lam0: contact force at zero torque (lam_x, lam_z) [N].
        lam_b: contact force per unit torque [N/(N m)].
        a0: (theta1ddot, theta2ddot) at zero torque [rad/s^2].
        b: (theta1ddot, theta2ddot) per unit torque [rad/(s^2 N m)].
    """

    h: float
    h_dot: float
    zeroing: float
    decoupling: float
    lam0: tuple[float, float]
    lam_b: tuple[float, float]
    a0: tuple[float, float]
    b: tuple[float, float]


def stance_terms(
    robot: Acrobot, data: pin.Data, q: np.ndarray, v: np.ndarray, d: float, phi_d: float
) -> StanceTerms:
    """:class:`StanceTerms` from one pass of Pinocchio (crba, nle, CoM and its Jacobian).

    With the foot pinned (its Jacobian is [I 0], zero drift) the stance dynamics (6) are the
    fixed-base acrobot: A thetaddot = (0, tau) - h_theta with A = M[2:, 2:], and
    lam = M[:2, 2:] thetaddot + h[:2] (:func:`pinhop.contact.pinned.pinned_affine`, the
    closed form of :class:`pinhop.contact.pinned.PinnedStance`). The same quantities as
    :func:`pinhop.paper.outputs.lie_derivatives` for :class:`ComElevationOutput`, without the 6x6
    KKT solve (this is the controller's and the predictor's hot path).

    Args:
        robot: the acrobot.
        data: a Pinocchio Data of ``robot.model`` owned by the caller.
        q: configuration (4,), foot on the ground.
        v: velocity (4,), foot at rest.
        d: ground point offset of h_lo [m].
        phi_d: line elevation [rad].
    """
    model = robot.model
    mass = pin.crba(model, data, q).tolist()
    bias = pin.nonLinearEffects(model, data, q, v).tolist()
    a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = pinned_affine(mass, bias)
    a0, b, lam0, lam_b = (a0_1, a0_2), (b_1, b_2), (l0_x, l0_z), (l1_x, l1_z)
    pin.centerOfMass(model, data, q, v, _ZERO4)
    jac = pin.jacobianCenterOfMass(model, data, q, False).tolist()
    com, vcom, acom = data.com[0].tolist(), data.vcom[0].tolist(), data.acom[0].tolist()
    rx, rz = com[0] - float(q[0]) - d, com[2] - float(q[1])
    rho2 = rx * rx + rz * rz
    vx, vz = vcom[0], vcom[2]
    grad1 = (rx * jac[2][2] - rz * jac[0][2]) / rho2
    grad2 = (rx * jac[2][3] - rz * jac[0][3]) / rho2
    h_dot = (rx * vz - rz * vx) / rho2
    drift = (rx * acom[2] - rz * acom[0]) / rho2 - 2.0 * h_dot * (rx * vx + rz * vz) / rho2
    decoupling = grad1 * b[0] + grad2 * b[1]
    free = grad1 * a0[0] + grad2 * a0[1] + drift
    h = (math.atan2(rz, rx) - phi_d + math.pi) % (2.0 * math.pi) - math.pi
    return StanceTerms(
        h=h,
        h_dot=h_dot,
        zeroing=-free / decoupling,
        decoupling=decoupling,
        lam0=lam0,
        lam_b=lam_b,
        a0=a0,
        b=b,
    )
