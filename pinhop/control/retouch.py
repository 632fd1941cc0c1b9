"""The elbow in an unplanned flight: land the re-touchdown inside the friction cone.

A push that releases the foot in stance (:mod:`pinhop.push`) starts a short flight that ends
when the foot meets the ground again; that touchdown is the inelastic no-slip impact of
:func:`pinhop.contact.touchdown_impact`, and the run goes on only if its impulse Lambda lies in
the cone (Lambda_z > 0, |Lambda_x| <= mu Lambda_z). In the flight the CoM follows its parabola
and the shape (theta1, theta2) obeys eq. (4)'s flight dynamics M_f(theta2) theta_ddot + h_f =
(0, tau) (the reduced-mass form, :func:`pinhop.robot.planar.flight_inertia`, L about the CoM
conserved, no gravity); the foot is the CoM minus the shape's offset
alpha1 e(theta1) + alpha2 e(theta1 + theta2) (:func:`pinhop.robot.planar.com_coefficients`).
The elbow torque only reshapes the robot, but that moves the foot relative to the CoM, hence
when it meets the ground, with which velocity and in which posture, hence Lambda.

:class:`RetouchPredictor` predicts the re-touchdown under an elbow law (a torque held for a
while, then the gait's PD hold) by RK4 on floats with a fixed step, the ground's crossing found
by a secant on the last step, and its impact's cone margin ``(mu Lambda_z - |Lambda_x|) /
|Lambda|`` (>= 0 inside the cone, < 0 outside or pulling; -inf if the elbow or the tip meets the
ground first). :class:`RetouchChooser` is the per-tick law: the PD hold is kept when its
predicted margin is at least :data:`SAFE_MARGIN`; otherwise each candidate (a torque of
:data:`CANDIDATES` held for one of :data:`DURATIONS`, then the hold) is predicted and the one
with the largest margin is applied now, re-chosen at the next tick; the hold if none beats it.
The controller uses the model and the plan's command mu, never the plant's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.contact.laws import touchdown_impact
from pinhop.errors import StateError
from pinhop.robot.model import Acrobot
from pinhop.robot.planar import com_coefficients, flight_inertia

__all__ = [
    "SAFE_MARGIN",
    "ElbowLaw",
    "Retouch",
    "RetouchChooser",
    "RetouchPredictor",
    "cone_margin",
]

SAFE_MARGIN = 0.2
"""A hold whose predicted re-touchdown has at least this cone margin ((mu Lambda_z -
|Lambda_x|) / |Lambda|) is kept: the elbow stays near the interrupted phase's reference, which
the re-plan after the touchdown starts from."""
CANDIDATES = (-1.0, -0.5, -0.25, 0.25, 0.5, 1.0)
"""The candidate torques as fractions of the torque limit."""
DURATIONS = (1e-3, 4e-3, 10e-3, math.inf)
"""[s] how long a candidate torque is held before the PD hold takes over (inf: to the
touchdown)."""
STEP = 5e-4
"""[s] RK4 step of the predicted flight."""
HORIZON = 0.3
"""[s] longest flight predicted (a foot not back by then: no prediction)."""
_SECANT = 3  # secant iterations on the crossing step
_SHORTEST = 1e-7  # [s] shortest first step off the ground


@dataclass(frozen=True)
class Retouch:
    """A predicted re-touchdown.

    Attributes:
        dt: time from now to the touchdown [s].
        q: configuration at the touchdown (4,).
        v_minus: velocity just before the impact (4,).
        impulse: the impact's impulse of the ground (Lambda_x, Lambda_z) [N s]; zero for a
            fall.
        margin: the cone margin (mu Lambda_z - |Lambda_x|) / |Lambda| (>= 0: inside the cone);
            -inf if the elbow or the tip meets the ground first (a fall).
        point: the point that meets the ground first: "foot", "elbow" or "tip".
    """

    dt: float
    q: np.ndarray
    v_minus: np.ndarray
    impulse: np.ndarray
    margin: float
    point: str = "foot"


@dataclass(frozen=True)
class ElbowLaw:
    """The elbow torque of a predicted flight: ``torque`` [N m] for ``duration`` [s] (None:
    the hold from the start), then the PD hold to the angle ``angle + rate s`` [rad] at
    ``rate`` [rad/s] with natural frequency ``frequency`` [rad/s] (gains scaled by the elbow's
    effective inertia in flight), clipped to the torque limit."""

    angle: float
    rate: float
    frequency: float
    torque: float | None = None
    duration: float = 0.0


def cone_margin(impulse: np.ndarray, mu: float) -> float:
    """(mu Lambda_z - |Lambda_x|) / |Lambda|: >= 0 inside the cone, < 0 outside or pulling."""
    lam_x, lam_z = float(impulse[0]), float(impulse[1])
    size = math.hypot(lam_x, lam_z)
    return (mu * lam_z - abs(lam_x)) / size if size > 0 else 0.0


class RetouchPredictor:
    """The re-touchdown of a flight under an :class:`ElbowLaw`, on the model.

    Args:
        model: the robot the controller believes in.
        mu: friction coefficient the impulse is judged against (the plan's command mu).
        step: RK4 step [s].
        horizon: longest flight predicted [s].

    Raises:
        StateError: mu not positive, or step or horizon not positive and finite.
    """

    def __init__(
        self, model: Acrobot, mu: float, step: float = STEP, horizon: float = HORIZON
    ) -> None:
        if not mu > 0:
            raise StateError(f"mu={mu!r}, expected a positive friction coefficient")
        if not (math.isfinite(step) and math.isfinite(horizon) and 0 < step <= horizon):
            raise StateError(
                f"step={step!r}, horizon={horizon!r}, expected 0 < step <= horizon [s]"
            )
        self.model, self.mu, self.step, self.horizon = model, float(mu), step, horizon
        p = model.params
        self._m11, self._m22, self._beta = flight_inertia(p)
        self._alpha = com_coefficients(p)
        self._l1, self._l2, self._g, self._limit = p.l1, p.l2, model.g, model.torque_limit

    def inertia(self, theta2: float) -> float:
        """The elbow's effective inertia in flight, 1 / (M_f^-1)_22 = det M_f / M_f11 [kg m^2]."""
        c = self._beta * math.cos(theta2)
        m11, m12, m22 = self._m11 + 2.0 * c, self._m22 + c, self._m22
        return (m11 * m22 - m12 * m12) / m11

    def elbow_torque(self, law: ElbowLaw, s: float, x: tuple[float, ...]) -> float:
        """The torque of ``law`` at s [s] into the prediction in the shape x = (theta,
        theta_dot) [N m]."""
        if law.torque is not None and s < law.duration:
            return law.torque
        w = law.frequency
        tau = self.inertia(x[1]) * (
            w * w * (law.angle + law.rate * s - x[1]) + 2.0 * w * (law.rate - x[3])
        )
        return max(-self._limit, min(self._limit, tau))

    def _rate(self, x: tuple[float, ...], tau: float) -> tuple[float, ...]:
        """(theta, theta_dot)' of the flight dynamics M_f theta_ddot + h_f = (0, tau)."""
        _, th2, w1, w2 = x
        c, s = self._beta * math.cos(th2), self._beta * math.sin(th2)
        m11, m12, m22 = self._m11 + 2.0 * c, self._m22 + c, self._m22
        r1 = s * (2.0 * w1 * w2 + w2 * w2)
        r2 = tau - s * w1 * w1
        det = m11 * m22 - m12 * m12
        return (w1, w2, (m22 * r1 - m12 * r2) / det, (m11 * r2 - m12 * r1) / det)

    def _rk4(self, x: tuple[float, ...], law: ElbowLaw, s: float, h: float) -> tuple[float, ...]:
        tau = self.elbow_torque(law, s, x)  # held across the step (a zero-order hold)
        k1 = self._rate(x, tau)
        k2 = self._rate(_plus(x, 0.5 * h, k1), tau)
        k3 = self._rate(_plus(x, 0.5 * h, k2), tau)
        k4 = self._rate(_plus(x, h, k3), tau)
        slope = tuple(
            b1 + 2.0 * (b2 + b3) + b4 for b1, b2, b3, b4 in zip(k1, k2, k3, k4, strict=True)
        )
        return _plus(x, h / 6.0, slope)

    def _foot(self, com: tuple[float, ...], s: float, x: tuple[float, ...]) -> tuple[float, ...]:
        """The foot (x, z, xdot, zdot) at s [s] from the CoM's parabola and the shape x."""
        t1, t12 = x[0], x[0] + x[1]
        w1, w12 = x[2], x[2] + x[3]
        a1, a2 = self._alpha
        cz, sz = com[3] - self._g * s, com[1] + com[3] * s - 0.5 * self._g * s * s
        return (
            com[0] + com[2] * s - a1 * math.cos(t1) - a2 * math.cos(t12),
            sz - a1 * math.sin(t1) - a2 * math.sin(t12),
            com[2] + a1 * w1 * math.sin(t1) + a2 * w12 * math.sin(t12),
            cz - a1 * w1 * math.cos(t1) - a2 * w12 * math.cos(t12),
        )

    def predict(self, q: np.ndarray, v: np.ndarray, law: ElbowLaw, ground: float) -> Retouch | None:
        """The re-touchdown from (q, v) under ``law``, the ground at height ``ground`` [m]
        (flat) under the foot; None if the foot is not back within the horizon.

        The foot is the planar base's origin (q[0], q[1]); its crossing of z = ground is found
        on the RK4 step that brackets it (from a point above the ground) by a secant on the
        step's length. A start on the ground (a released foot) first steps off it by a step
        halved until it ends above the ground; if none does, the touchdown is now.
        """
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        a1, a2 = self._alpha
        t1, t12 = float(q[2]), float(q[2] + q[3])
        w1, w12 = float(v[2]), float(v[2] + v[3])
        com = (
            float(q[0]) + a1 * math.cos(t1) + a2 * math.cos(t12),
            float(q[1]) + a1 * math.sin(t1) + a2 * math.sin(t12),
            float(v[0]) - a1 * w1 * math.sin(t1) - a2 * w12 * math.sin(t12),
            float(v[1]) + a1 * w1 * math.cos(t1) + a2 * w12 * math.cos(t12),
        )
        x: tuple[float, ...] = (t1, float(q[3]), float(v[2]), float(v[3]))
        s = 0.0
        if q[1] <= ground:
            h = self.step
            while h > _SHORTEST and self._foot(com, h, self._rk4(x, law, 0.0, h))[1] <= ground:
                h *= 0.5
            if h <= _SHORTEST:
                return self._retouch(com, 0.0, x)
            x, s = self._rk4(x, law, 0.0, h), h
        h = self.step
        while s < self.horizon:
            nxt = self._rk4(x, law, s, h)
            foot = self._foot(com, s + h, nxt)
            if foot[1] <= ground and foot[3] < 0:
                return self._crossing(com, x, s, h, law, ground)
            x, s = nxt, s + h
            fallen = self._fallen(foot[1], x, ground)
            if fallen:
                y = self._state(com, s, x)
                return Retouch(s, y[:4], y[4:], np.zeros(2), -math.inf, fallen)
        return None

    def _fallen(self, foot_z: float, x: tuple[float, ...], ground: float) -> str:
        """ "elbow" or "tip" if that point is on or below the (flat) ground, else "": z =
        z_foot + l1 sin theta1, and + l2 sin(theta1 + theta2)."""
        elbow = foot_z + self._l1 * math.sin(x[0])
        if elbow <= ground:
            return "elbow"
        return "tip" if elbow + self._l2 * math.sin(x[0] + x[1]) <= ground else ""

    def _crossing(
        self,
        com: tuple[float, ...],
        x: tuple[float, ...],
        s: float,
        h: float,
        law: ElbowLaw,
        ground: float,
    ) -> Retouch:
        """The touchdown inside the step of length h from x (at s [s], the foot above
        ``ground``) that ends on or below it: a secant on the step's length."""

        def height(d: float) -> float:
            return self._foot(com, s + d, self._rk4(x, law, s, d))[1] - ground

        low, z_low = 0.0, self._foot(com, s, x)[1] - ground
        high, z_high = h, height(h)
        d = high
        for _ in range(_SECANT):
            if z_high == z_low:
                break
            d = low - z_low * (high - low) / (z_high - z_low)
            z = height(d)
            if z > 0:
                low, z_low = d, z
            else:
                high, z_high = d, z
        return self._retouch(com, s + d, self._rk4(x, law, s, d))

    def _state(self, com: tuple[float, ...], s: float, x: tuple[float, ...]) -> np.ndarray:
        """(q, v) at s [s] from the CoM's parabola and the shape x, shape (8,)."""
        foot = self._foot(com, s, x)
        return np.array([foot[0], foot[1], x[0], x[1], foot[2], foot[3], x[2], x[3]])

    def _retouch(self, com: tuple[float, ...], s: float, x: tuple[float, ...]) -> Retouch:
        """The impact of the state reached s [s] from now with the shape x."""
        y = self._state(com, s, x)
        impulse = touchdown_impact(self.model, y[:4], y[4:]).impulse
        return Retouch(s, y[:4], y[4:], impulse, cone_margin(impulse, self.mu))


def _plus(x: tuple[float, ...], h: float, k: tuple[float, ...]) -> tuple[float, ...]:
    """x + h k on tuples of floats."""
    return tuple(a + h * b for a, b in zip(x, k, strict=True))


class RetouchChooser:
    """The elbow torque of an unplanned flight's tick (module docstring).

    Args:
        predictor: the re-touchdown predictor (the model and the plan's mu).
        frequency: natural frequency of the PD hold [rad/s].
        candidates: candidate torques as fractions of the model's torque limit.
        durations: how long each candidate is held before the hold [s].
    """

    def __init__(
        self,
        predictor: RetouchPredictor,
        frequency: float,
        candidates: tuple[float, ...] = CANDIDATES,
        durations: tuple[float, ...] = DURATIONS,
    ) -> None:
        limit = predictor.model.torque_limit
        self.predictor, self.frequency = predictor, frequency
        self.torques = tuple(limit * c for c in candidates)
        self.durations = durations
        self.last: Retouch | None = None  # the chosen law's prediction at the last tick

    def hold(self, q: np.ndarray, v: np.ndarray, angle: float, rate: float) -> float:
        """The PD hold's torque now [N m] (clipped to the limit)."""
        law = ElbowLaw(angle, rate, self.frequency)
        return self.predictor.elbow_torque(
            law, 0.0, (float(q[2]), float(q[3]), float(v[2]), float(v[3]))
        )

    def torque(
        self, q: np.ndarray, v: np.ndarray, angle: float, rate: float, ground: float
    ) -> float:
        """The torque [N m] for this tick from (q, v), the hold to ``angle`` [rad] at ``rate``
        [rad/s] (the interrupted phase's reference now), the ground's height under the foot
        ``ground`` [m]."""
        predict = self.predictor.predict
        hold = ElbowLaw(angle, rate, self.frequency)
        best, chosen = predict(q, v, hold, ground), self.hold(q, v, angle, rate)
        if best is None or best.margin < SAFE_MARGIN:
            for tau in self.torques:
                for duration in self.durations:
                    law = ElbowLaw(angle, rate, self.frequency, tau, duration)
                    retouch = predict(q, v, law, ground)
                    if retouch is not None and (best is None or retouch.margin > best.margin):
                        best, chosen = retouch, tau
        self.last = best
        return chosen
