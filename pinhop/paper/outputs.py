"""Output functions h(q, t) and their Lie derivatives, independent of the contact mode.

An output is a scalar function h(q, t) of the configuration and time. Along the dynamics
a = a0(q, v) + b(q, v) tau (stance, eq. (6), or flight, eq. (4)) its derivatives are

    hdot  = L_f h              = dh/dq v + dh/dt,
    hddot = L_f^2 h + L_g L_f h tau,
    L_f^2 h   = dh/dq a0 + (v^T H_qq v + 2 H_qt v + h_tt),    L_g L_f h = dh/dq b,

so relative degree 2 holds wherever L_g L_f h != 0. The output-zeroing input of eq. (11)
(and (18)) is c = -L_f^2 h / L_g L_f h; the stabilised input adds -k1 h - k2 hdot to hddot.
Everything is computed from Pinocchio quantities (mass matrix, bias, CoM Jacobian and its
time variation, the contact Jacobian and drift), not by finite differences.

Ready-made outputs: :class:`LinearOutput` a theta1 + theta2 - s(t) (phase B's h_tdb),
:class:`JointOutput` theta2 - r(t) (the flight output h_fl of eq. (18) is its constant case),
and :class:`ComElevationOutput` phi(theta, d) - phi_d (the lift-off output h_lo of eq. (8)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from pinhop.contact.laws import foot_drift, foot_jacobian, stance_kkt
from pinhop.errors import OutputError, SingularityError
from pinhop.robot.model import NQ, Acrobot

__all__ = [
    "MODES",
    "AffineDynamics",
    "ComElevationOutput",
    "ConstantReference",
    "JointOutput",
    "LieDerivatives",
    "LinearOutput",
    "Output",
    "OutputError",
    "PolynomialReference",
    "Reference",
    "affine_dynamics",
    "affine_dynamics_full",
    "lie_derivatives",
    "output_zeroing_torque",
    "stabilised_torque",
]

MODES = ("stance", "flight")
DEFAULT_MIN_DECOUPLING = 1e-6


@runtime_checkable
class Output(Protocol):
    """A scalar output h(q, t) with the partial derivatives the Lie derivatives need."""

    def value(self, q: np.ndarray, t: float) -> float:
        """h(q, t)."""
        ...

    def jacobian(self, q: np.ndarray, t: float) -> np.ndarray:
        """dh/dq, shape (4,)."""
        ...

    def dt(self, q: np.ndarray, t: float) -> float:
        """Partial derivative dh/dt."""
        ...

    def drift(self, q: np.ndarray, v: np.ndarray, t: float) -> float:
        """d^2h/dt^2 at zero acceleration: v^T H_qq v + 2 H_qt v + h_tt."""
        ...


class Reference(Protocol):
    """A time-varying reference r(t) with its first and second derivatives."""

    def __call__(self, t: float, /) -> tuple[float, float, float]:
        """(r, rdot, rddot) at time t [rad, rad/s, rad/s^2]."""
        ...


@dataclass(frozen=True)
class ConstantReference:
    """r(t) = value, e.g. theta2td of the flight output (18) [rad]."""

    value: float

    def __call__(self, t: float) -> tuple[float, float, float]:
        return (self.value, 0.0, 0.0)


class PolynomialReference:
    """r(t) = sum_k coefficients[k] t^k, e.g. phase B's s(t) [rad].

    Args:
        coefficients: polynomial coefficients, lowest degree first.
    """

    def __init__(self, coefficients: ArrayLike) -> None:
        values = np.asarray(coefficients, dtype=float)
        if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
            raise OutputError(
                f"coefficients={values!r}, expected a non-empty 1-D array of finite values"
            )
        self.polynomial = np.polynomial.Polynomial(values)
        self._first = self.polynomial.deriv(1)
        self._second = self.polynomial.deriv(2)

    def __call__(self, t: float) -> tuple[float, float, float]:
        return (float(self.polynomial(t)), float(self._first(t)), float(self._second(t)))


class LinearOutput:
    """h(q, t) = a theta1 + theta2 - s(t): phase B's output h_tdb (section 5.2.1).

    Args:
        a: weight of theta1 (the ratio of the increments of theta1 and theta2).
        reference: s(t) with its derivatives, or a constant [rad].
    """

    def __init__(self, a: float, reference: Reference | float) -> None:
        if not math.isfinite(a):
            raise OutputError(f"{a=}, expected a finite weight")
        self.a = float(a)
        self.reference = (
            ConstantReference(float(reference))
            if isinstance(reference, (int, float))
            else reference
        )
        self._gradient = np.array([0.0, 0.0, self.a, 1.0])

    def value(self, q: np.ndarray, t: float) -> float:
        return float(self.a * q[2] + q[3] - self.reference(t)[0])

    def jacobian(self, q: np.ndarray, t: float) -> np.ndarray:
        return self._gradient.copy()

    def dt(self, q: np.ndarray, t: float) -> float:
        return -self.reference(t)[1]

    def drift(self, q: np.ndarray, v: np.ndarray, t: float) -> float:
        return -self.reference(t)[2]


class JointOutput(LinearOutput):
    """h(q, t) = theta2 - r(t); with a constant r = theta2td it is h_fl of eq. (18).

    Args:
        reference: r(t) with its derivatives, or a constant [rad].
    """

    def __init__(self, reference: Reference | float) -> None:
        super().__init__(0.0, reference)


class ComElevationOutput:
    """The lift-off output h_lo(theta, d) = phi(theta, d) - phi_d of eq. (8).

    phi is the elevation angle of the CoM seen from the ground point P = O + (d, 0): the point
    at signed horizontal distance d [m] from the foot O (d > 0: on the +x side, the side the
    robot moves to for phi_d < 90 deg), at the foot's height. It depends on theta only (the CoM
    relative to the foot), so it is the same function in stance and in flight. h_lo = 0 keeps
    the CoM on the straight line l through P at elevation phi_d.

    Args:
        d: ground point offset [m].
        phi_d: desired elevation, in (0, pi) [rad].
    """

    def __init__(self, robot: Acrobot, d: float, phi_d: float) -> None:
        if not math.isfinite(d):
            raise OutputError(f"{d=}, expected a finite offset [m]")
        if not 0.0 < phi_d < math.pi:
            raise OutputError(f"{phi_d=} rad, expected 0 < phi_d < pi (the CoM above ground)")
        self.robot = robot
        self.d = float(d)
        self.phi_d = float(phi_d)

    def _relative(self, q: np.ndarray) -> np.ndarray:
        """CoM relative to the ground point P [m]."""
        com = pin.centerOfMass(self.robot.model, self.robot.data, q)
        return np.array([com[0] - q[0] - self.d, com[2] - q[1]])

    def elevation(self, q: np.ndarray) -> float:
        """phi(theta, d) [rad]."""
        r = self._relative(q)
        return math.atan2(r[1], r[0])

    def value(self, q: np.ndarray, t: float) -> float:
        return _wrap(self.elevation(q) - self.phi_d)

    def jacobian(self, q: np.ndarray, t: float) -> np.ndarray:
        r = self._relative(q)
        jr = self._relative_jacobian(q)
        return (r[0] * jr[1] - r[1] * jr[0]) / (r @ r)

    def _relative_jacobian(self, q: np.ndarray) -> np.ndarray:
        jac = pin.jacobianCenterOfMass(self.robot.model, self.robot.data, q)[[0, 2], :]
        jac[0, 0] -= 1.0
        jac[1, 1] -= 1.0
        return jac

    def dt(self, q: np.ndarray, t: float) -> float:
        return 0.0

    def drift(self, q: np.ndarray, v: np.ndarray, t: float) -> float:
        model, data = self.robot.model, self.robot.data
        pin.centerOfMass(model, data, q, v, np.zeros(NQ))
        r = np.array([data.com[0][0] - q[0] - self.d, data.com[0][2] - q[1]])
        r_dot = np.array([data.vcom[0][0] - v[0], data.vcom[0][2] - v[1]])
        r_ddot = data.acom[0][[0, 2]]
        rho2 = r @ r
        phi_dot = (r[0] * r_dot[1] - r[1] * r_dot[0]) / rho2
        return float(
            (r[0] * r_ddot[1] - r[1] * r_ddot[0]) / rho2 - 2.0 * phi_dot * (r @ r_dot) / rho2
        )


def _wrap(angle: float) -> float:
    """Angle wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class AffineDynamics:
    """The dynamics at one state, affine in the elbow torque.

    Attributes:
        a0: acceleration at zero torque, shape (4,) [m/s^2, rad/s^2].
        b: acceleration per unit torque, shape (4,) [1/(kg m^2) or 1/(kg m)].
        lam0: contact force at zero torque (lam_x, lam_z) [N] (zeros in flight).
        lam_b: contact force per unit torque [N/(N m)] (zeros in flight).
    """

    a0: np.ndarray
    b: np.ndarray
    lam0: np.ndarray
    lam_b: np.ndarray


def affine_dynamics_full(robot: Acrobot, q: np.ndarray, v: np.ndarray, mode: str) -> AffineDynamics:
    """a = a0 + b tau and lam = lam0 + lam_b tau, in stance (eq. (6)) or flight (eq. (4)).

    Stance solves the KKT system [M -J^T; J 0] [a; lam] = [S tau - h; -Jdot v] with the foot's
    Jacobian and classical-acceleration drift; flight solves M a = S tau - h.

    Args:
        robot: the acrobot.
        q: configuration (4,).
        v: velocity (4,).
        mode: "stance" (foot pinned) or "flight".
    """
    q = robot.check_q(q)
    v = robot.check_v(v)
    mass = robot.mass_matrix(q)
    bias = pin.nonLinearEffects(robot.model, robot.data, q, v)
    selection = robot.actuation()
    if mode == "flight":
        solution = np.linalg.solve(mass, np.column_stack((-bias, selection)))
        zeros = np.zeros(2)
        return AffineDynamics(solution[:, 0], solution[:, 1], zeros, zeros.copy())
    if mode != "stance":
        raise OutputError(f"{mode=}, expected one of {MODES}")
    jac, drift = foot_jacobian(robot, q), foot_drift(robot, q, v)
    return AffineDynamics(*stance_kkt(mass, bias, jac, drift, selection))


def affine_dynamics(
    robot: Acrobot, q: np.ndarray, v: np.ndarray, mode: str
) -> tuple[np.ndarray, np.ndarray]:
    """(a0, b) with a = a0 + b tau: pinned foot (eq. (6)) or flight (eq. (4)).

    Args:
        robot: the acrobot.
        q: configuration (4,).
        v: velocity (4,).
        mode: "stance" or "flight".
    """
    dyn = affine_dynamics_full(robot, q, v, mode)
    return dyn.a0, dyn.b


@dataclass(frozen=True)
class LieDerivatives:
    """h and its Lie derivatives at one state: hddot = Lf2_h + LgLf_h tau.

    Attributes:
        h: output value.
        Lf_h: hdot [1/s].
        Lf2_h: hddot at zero torque [1/s^2].
        LgLf_h: hddot per unit torque, the decoupling term [1/(s^2 N m)].
    """

    h: float
    Lf_h: float
    Lf2_h: float
    LgLf_h: float


def lie_derivatives(
    robot: Acrobot, output: Output, q: np.ndarray, v: np.ndarray, t: float, mode: str
) -> LieDerivatives:
    """Lie derivatives of ``output`` along the stance (6) or flight (4) dynamics.

    Args:
        robot: the acrobot.
        output: the output h(q, t).
        q: configuration (4,).
        v: velocity (4,).
        t: time [s].
        mode: "stance" or "flight".
    """
    a0, b = affine_dynamics(robot, q, v, mode)
    grad = output.jacobian(q, t)
    return LieDerivatives(
        h=output.value(q, t),
        Lf_h=float(grad @ v + output.dt(q, t)),
        Lf2_h=float(grad @ a0 + output.drift(q, v, t)),
        LgLf_h=float(grad @ b),
    )


def _decoupling(lie: LieDerivatives, q: np.ndarray, v: np.ndarray, min_decoupling: float) -> float:
    if abs(lie.LgLf_h) < min_decoupling:
        raise SingularityError(
            f"L_g L_f h = {lie.LgLf_h:.3e} at q={np.array2string(q, precision=6)}, "
            f"v={np.array2string(v, precision=6)}: expected |L_g L_f h| >= {min_decoupling:g} "
            "(relative degree 2 is lost here)"
        )
    return lie.LgLf_h


def output_zeroing_torque(
    robot: Acrobot,
    output: Output,
    q: np.ndarray,
    v: np.ndarray,
    t: float,
    mode: str,
    min_decoupling: float = DEFAULT_MIN_DECOUPLING,
) -> float:
    """The output-zeroing input c = -L_f^2 h / L_g L_f h of eqs. (11), (18) [N m].

    Args:
        robot: the acrobot.
        output: the output h(q, t).
        q: configuration (4,).
        v: velocity (4,).
        t: time [s].
        mode: "stance" or "flight".
        min_decoupling: raise SingularityError where |L_g L_f h| is below this.
    """
    lie = lie_derivatives(robot, output, q, v, t, mode)
    return -lie.Lf2_h / _decoupling(lie, q, v, min_decoupling)


def stabilised_torque(
    robot: Acrobot,
    output: Output,
    q: np.ndarray,
    v: np.ndarray,
    t: float,
    mode: str,
    k1: float,
    k2: float,
    min_decoupling: float = DEFAULT_MIN_DECOUPLING,
) -> float:
    """The torque that makes xi'' = -k1 xi - k2 xi' (xi = (h, hdot)) [N m].

    Args:
        robot: the acrobot.
        output: the output h(q, t).
        q: configuration (4,).
        v: velocity (4,).
        t: time [s].
        mode: "stance" or "flight".
        k1: stiffness gain [1/s^2].
        k2: damping gain [1/s].
        min_decoupling: raise SingularityError where |L_g L_f h| is below this.
    """
    lie = lie_derivatives(robot, output, q, v, t, mode)
    return -(lie.Lf2_h + k1 * lie.h + k2 * lie.Lf_h) / _decoupling(lie, q, v, min_decoupling)
