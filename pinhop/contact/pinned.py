"""The pinned stance: eq. (6) with the foot on the planar base (J = [I2 0], Jdot v = 0), the fast
route of the simulator and the stance QP, from the compiled kernel where it loads
(:mod:`pinhop.compiled`) and held to :func:`pinhop.contact.stance_kkt` (the sign convention
of the contact force is stated in :mod:`pinhop.contact.laws`).
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pinocchio as pin

from pinhop.contact.laws import _IN, _OUT, StanceDynamics, foot_drift, foot_jacobian
from pinhop.errors import ModelError, StateError
from pinhop.robot.model import Acrobot

__all__ = ["PinnedStance", "pinned_affine"]


def pinned_affine(mass: list[list[float]], bias: list[float]) -> tuple[float, ...]:
    """Eq. (6) with the foot pinned as affine maps of the torque, from M(q) (4x4, as nested
    lists) and h(q, v) (4, a list): the closed form of :class:`PinnedStance` (its docstring),
    A thetaddot = (0, tau) - h[2:], A = M[2:, 2:], and lam = M[:2, 2:] thetaddot + h[:2],
    on Python floats.

    Returns:
        (a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z): thetaddot = a0 + b tau [rad/s^2,
        rad/(s^2 N m)] and lam = l0 + l1 tau [N, N/(N m)].
    """
    m0, m1, m2, m3 = mass
    a11, a12, a22 = m2[2], m2[3], m3[3]
    det = a11 * a22 - a12 * a12
    h2, h3 = bias[2], bias[3]
    a0_1 = (a12 * h3 - a22 * h2) / det
    a0_2 = (a12 * h2 - a11 * h3) / det
    b_1 = -a12 / det
    b_2 = a11 / det
    return (
        a0_1,
        a0_2,
        b_1,
        b_2,
        m0[2] * a0_1 + m0[3] * a0_2 + bias[0],
        m1[2] * a0_1 + m1[3] * a0_2 + bias[1],
        m0[2] * b_1 + m0[3] * b_2,
        m1[2] * b_1 + m1[3] * b_2,
    )


class PinnedStance:
    """Eq. (6) with the foot pinned, as the fixed-base acrobot on (theta1, theta2): the fast path.

    The foot is the body frame of link 1, which sits on the PZ joint of the planar base, so its
    Jacobian is exactly [I2 0] and its drift Jdot v is zero (checked at construction, at seeded
    states, against :func:`foot_jacobian` and :func:`foot_drift`). The contact then reads
    a[:2] = 0 and eq. (6) splits into

        A thetaddot = (0, tau) - h[2:],   A = M[2:, 2:],
        lam = M[:2, 2:] thetaddot + h[:2],

    from one ``crba`` and one ``nonLinearEffects`` pass on the kernel's own Data and 2x2
    arithmetic on Python floats (no 6x6 KKT solve); or, where the robot's compiled kernel
    loads (:func:`pinhop.compiled.load_kernel`: the same closed form as C, checked against
    Pinocchio when it is built), from one call into it (about 2 us instead of 10 here). Both
    agree with :func:`stance_dynamics` to rounding; that general route stays the reference.

    :meth:`accelerations` gives thetaddot alone in one Pinocchio pass, ABA on the fixed-base arm
    (the same URDF on the foot's revolute joint, the robot's gravity; checked at construction
    against the crba/nle route): the stages of the sampled simulator's Pinocchio route, which
    need no lam.

    The hot-path methods :meth:`affine`, :meth:`solve` and :meth:`accelerations` take float
    arrays (:meth:`affine_of` lists of floats) and do not check them; :meth:`dynamics` does.
    ``mass`` (4x4) and ``bias`` (4,) are M(q) and h(q, v) at the state of the last
    :meth:`affine` call (fresh arrays, for the stance QP; computed on first access after that
    call).

    Args:
        robot: the acrobot.
        compiled: use the compiled kernel where it loads (False: always crba/nle).

    Raises:
        ModelError: the foot Jacobian is not [I2 0] or its drift is not zero, or the fixed-base
            arm disagrees with the pinned robot.
    """

    def __init__(self, robot: Acrobot, compiled: bool = True) -> None:
        # lazily: the compiled kernels import CasADi (pinhop.robot.symbolic), a second to load
        from pinhop.compiled.check import load_kernel

        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self._state = ([0.0] * 4, [0.0] * 4)
        self._mass: np.ndarray | None = np.zeros((4, 4))
        self._bias: np.ndarray | None = np.zeros(4)
        kernel = load_kernel(robot) if compiled else None
        self.compiled = kernel is not None
        if kernel is not None:
            self._io = (ctypes.c_double * 12)()
            self._address = ctypes.addressof(self._io)
            self._kernel_affine = kernel.stance_affine
            self._kernel_affine_many = kernel.stance_affine_many
        self.arm = pin.buildModelFromXML(
            robot.urdf_xml, pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0]))
        )
        self.arm.gravity = robot.model.gravity
        self.arm_data = self.arm.createData()
        rng = np.random.default_rng(0)
        for _ in range(3):
            q = np.concatenate([rng.normal(size=2), rng.uniform(-math.pi, math.pi, size=2)])
            v = rng.normal(scale=3.0, size=4)
            jac = foot_jacobian(robot, q)
            drift = foot_drift(robot, q, v)
            if np.max(np.abs(jac - np.eye(2, 4))) > 1e-14 or np.max(np.abs(drift)) > 1e-12:
                raise ModelError(
                    f"foot Jacobian {jac.tolist()} and drift {drift.tolist()} at q={q}, v={v}, "
                    "expected [I2 0] and 0 (the foot on the planar base)"
                )
            v[:2] = 0.0
            tau = float(rng.normal(scale=10.0))
            arm = self.accelerations(q[2:].copy(), v[2:].copy(), np.array([0.0, tau]))
            pinned = np.array(self.solve(q, v, tau)[:2])
            if np.max(np.abs(arm - pinned)) > 1e-9 * max(1.0, np.max(np.abs(pinned))):
                raise ModelError(
                    f"fixed-base arm gives thetaddot={arm.tolist()}, the pinned robot "
                    f"{pinned.tolist()} at q={q}, v={v}, tau={tau}; expected the same"
                )

    @property
    def mass(self) -> np.ndarray:
        """M(q) (4x4) at the last :meth:`affine` call's state."""
        if self._mass is None:
            self._mass = pin.crba(self.model, self.data, np.array(self._state[0], dtype=float))
        return self._mass

    @property
    def bias(self) -> np.ndarray:
        """h(q, v) (4,) at the last :meth:`affine` call's state."""
        if self._bias is None:
            q, v = (np.array(x, dtype=float) for x in self._state)
            self._bias = pin.nonLinearEffects(self.model, self.data, q, v)
        return self._bias

    def accelerations(
        self, theta: np.ndarray, theta_dot: np.ndarray, joint_torque: np.ndarray
    ) -> np.ndarray:
        """thetaddot (2,) [rad/s^2] of the pinned robot at angles theta (2,) [rad], rates
        theta_dot (2,) [rad/s] and joint torques (0, tau) (2,) [N m], by ABA on the arm."""
        return pin.aba(self.arm, self.arm_data, theta, theta_dot, joint_torque)

    def affine(self, q: np.ndarray, v: np.ndarray) -> tuple[float, ...]:
        """Eq. (6) as affine maps of the torque, thetaddot = a0 + b tau and lam = l0 + l1 tau.

        Returns:
            (a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z) as floats [rad/s^2, rad/(s^2 N m),
            N, N/(N m)]; the base accelerations are 0.
        """
        if self.compiled:
            return self.affine_of(q.tolist(), v.tolist())
        model, data = self.model, self.data
        self._mass = pin.crba(model, data, q)
        self._bias = pin.nonLinearEffects(model, data, q, v)
        return pinned_affine(self._mass.tolist(), self._bias.tolist())

    def affine_of(self, q: list[float], v: list[float]) -> tuple[float, ...]:
        """:meth:`affine` at the state given as two lists of 4 floats (a controller's tick:
        one compiled call, no array conversion)."""
        if not self.compiled:
            return self.affine(np.array(q, dtype=float), np.array(v, dtype=float))
        self._state = (q, v)
        self._mass = self._bias = None
        _IN.pack_into(self._io, 0, q[2], q[3], v[2], v[3])
        self._kernel_affine(self._address)
        return _OUT.unpack_from(self._io, 32)

    def solve(self, q: np.ndarray, v: np.ndarray, tau: float) -> tuple[float, float, float, float]:
        """(theta1ddot, theta2ddot, lam_x, lam_z) under elbow torque tau [N m]."""
        a0_1, a0_2, b_1, b_2, l0_x, l0_z, l1_x, l1_z = self.affine(q, v)
        return a0_1 + b_1 * tau, a0_2 + b_2 * tau, l0_x + l1_x * tau, l0_z + l1_z * tau

    def solve_many(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """:meth:`solve` at n states at once (one kernel call where compiled; ``mass`` and
        ``bias`` are left as they were).

        Args:
            q: configurations (n, 4), feet on the ground.
            v: velocities (n, 4), feet at rest.
            tau: elbow torques (n,) [N m].

        Returns:
            (n, 4) rows (theta1ddot, theta2ddot, lam_x, lam_z) [rad/s^2, N].

        Raises:
            StateError: the shapes do not match.
        """
        q, v, tau = (np.asarray(x, dtype=float) for x in (q, v, tau))
        n = tau.shape[0] if tau.ndim == 1 else -1
        if q.shape != (n, 4) or v.shape != (n, 4):
            raise StateError(
                f"q.shape={q.shape}, v.shape={v.shape}, tau.shape={tau.shape}; expected (n, 4), "
                "(n, 4) and (n,)"
            )
        if self.compiled:
            states = np.ascontiguousarray(np.hstack([q[:, 2:], v[:, 2:]]))
            maps = np.empty((n, 8))
            self._kernel_affine_many(states.ctypes.data, maps.ctypes.data, n)
        else:
            saved = (self._state, self._mass, self._bias)
            maps = np.array([self.affine(a, b) for a, b in zip(q, v, strict=True)]).reshape(n, 8)
            self._state, self._mass, self._bias = saved
        return maps[:, [0, 1, 4, 5]] + maps[:, [2, 3, 6, 7]] * tau[:, None]

    def dynamics(self, q: np.ndarray, v: np.ndarray, tau: float) -> StanceDynamics:
        """The same result as :func:`stance_dynamics` (inputs checked)."""
        q = self.robot.check_q(q)
        v = self.robot.check_v(v)
        dd1, dd2, lam_x, lam_z = self.solve(q, v, float(tau))
        return StanceDynamics(a=np.array([0.0, 0.0, dd1, dd2]), lam=np.array([lam_x, lam_z]))
