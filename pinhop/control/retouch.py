"""The elbow in an unplanned flight: land the re-touchdown inside the friction cone.

A push that releases the foot in stance (:mod:`pinhop.push`) starts a short flight that ends
when the foot meets the ground again; that touchdown is the inelastic no-slip impact of
:func:`pinhop.contact.touchdown_impact`, and the run goes on only if its impulse Lambda lies in
the cone (Lambda_z > 0, |Lambda_x| <= mu Lambda_z). In the flight the CoM follows its parabola
and L about it is conserved (eq. (4)); the elbow torque only reshapes the robot, but that moves
the foot relative to the CoM, hence when it meets the ground and with which velocity and
posture, hence Lambda.

:class:`RetouchPredictor` predicts the re-touchdown under a torque held constant to it (the
model's flight dynamics, Pinocchio's ABA, by RK4 with a fixed step, the crossing of the ground
found by a secant on the last step) and its impact's cone margin
``(mu Lambda_z - |Lambda_x|) / |Lambda|`` (>= 0 inside the cone, < 0 outside or pulling).
:class:`RetouchChooser` is the per-tick law: the hold's torque (the gait's PD) is kept when its
predicted margin is at least :data:`SAFE_MARGIN`; otherwise the candidate torque (a few over
the torque limit, each held to the predicted touchdown and re-chosen at the next tick) with
the largest predicted margin, the hold if none beats it. The controller uses the model and the
plan's command mu, never the plant's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from pinhop.contact import touchdown_impact
from pinhop.errors import StateError
from pinhop.model import Acrobot

__all__ = ["SAFE_MARGIN", "Retouch", "RetouchChooser", "RetouchPredictor"]

SAFE_MARGIN = 0.2
"""A hold whose predicted re-touchdown has at least this cone margin ((mu Lambda_z -
|Lambda_x|) / |Lambda|) is kept: the elbow stays near the interrupted phase's reference, which
the re-plan after the touchdown starts from."""
CANDIDATES = (-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0)
"""The candidate torques as fractions of the torque limit."""
STEP = 5e-4
"""[s] RK4 step of the predicted flight."""
HORIZON = 0.3
"""[s] longest flight predicted (a foot not back by then: no prediction)."""
_SECANT = 3  # secant iterations on the crossing step


@dataclass(frozen=True)
class Retouch:
    """A predicted re-touchdown.

    Attributes:
        dt: time from now to the touchdown [s].
        q: configuration at the touchdown (4,).
        v_minus: velocity just before the impact (4,).
        impulse: the impact's impulse of the ground (Lambda_x, Lambda_z) [N s].
        margin: the cone margin (mu Lambda_z - |Lambda_x|) / |Lambda| (>= 0: inside the cone).
    """

    dt: float
    q: np.ndarray
    v_minus: np.ndarray
    impulse: np.ndarray
    margin: float


def cone_margin(impulse: np.ndarray, mu: float) -> float:
    """(mu Lambda_z - |Lambda_x|) / |Lambda|: >= 0 inside the cone, < 0 outside or pulling."""
    lam_x, lam_z = float(impulse[0]), float(impulse[1])
    size = math.hypot(lam_x, lam_z)
    return (mu * lam_z - abs(lam_x)) / size if size > 0 else 0.0


class RetouchPredictor:
    """The re-touchdown of a flight under a constant elbow torque, on the model.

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
            raise StateError(f"step={step!r}, horizon={horizon!r}, expected 0 < step <= horizon [s]")
        self.model, self.mu, self.step, self.horizon = model, float(mu), step, horizon
        self._actuation = model.actuation()

    def _rate(self, y: np.ndarray, tau: float) -> np.ndarray:
        a = pin.aba(self.model.model, self.model.data, y[:4], y[4:], self._actuation * tau)
        return np.concatenate([y[4:], a])

    def _rk4(self, y: np.ndarray, tau: float, h: float) -> np.ndarray:
        k1 = self._rate(y, tau)
        k2 = self._rate(y + 0.5 * h * k1, tau)
        k3 = self._rate(y + 0.5 * h * k2, tau)
        k4 = self._rate(y + h * k3, tau)
        return y + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def predict(self, q: np.ndarray, v: np.ndarray, tau: float, ground: float) -> Retouch | None:
        """The re-touchdown from (q, v) under the torque tau [N m] held, the ground at height
        ``ground`` [m] under the foot; None if the foot is not back within the horizon.

        The foot is the planar base's origin (q[0], q[1]); the crossing of z = ground is found
        on the RK4 step that brackets it by a secant on the step's length.
        """
        y = np.concatenate([np.asarray(q, dtype=float), np.asarray(v, dtype=float)])
        h, t = self.step, 0.0
        while t < self.horizon:
            nxt = self._rk4(y, tau, h)
            if nxt[1] <= ground and nxt[5] < 0:
                return self._crossing(y, t, h, tau, ground)
            y, t = nxt, t + h
        return None

    def _crossing(self, y: np.ndarray, t: float, h: float, tau: float, ground: float) -> Retouch:
        """The touchdown inside the step of length h from y (at t [s]) that ends below
        ``ground``: a secant on the step's length."""
        low, z_low = 0.0, float(y[1]) - ground
        high, z_high = h, float(self._rk4(y, tau, h)[1]) - ground
        s = high
        for _ in range(_SECANT):
            s = low - z_low * (high - low) / (z_high - z_low)
            z = float(self._rk4(y, tau, s)[1]) - ground
            if z > 0:
                low, z_low = s, z
            else:
                high, z_high = s, z
        end = self._rk4(y, tau, s)
        q, v_minus = end[:4].copy(), end[4:].copy()
        q[1] = ground
        impulse = touchdown_impact(self.model, q, v_minus).impulse
        return Retouch(t + s, q, v_minus, impulse, cone_margin(impulse, self.mu))


class RetouchChooser:
    """The elbow torque of an unplanned flight's tick (module docstring).

    Args:
        predictor: the re-touchdown predictor (the model and the plan's mu).
        candidates: candidate torques as fractions of the model's torque limit.
    """

    def __init__(self, predictor: RetouchPredictor, candidates: tuple[float, ...] = CANDIDATES):
        limit = predictor.model.torque_limit
        self.predictor = predictor
        self.torques = tuple(limit * c for c in candidates)
        self.last: Retouch | None = None  # the chosen torque's prediction at the last tick

    def torque(self, q: np.ndarray, v: np.ndarray, hold: float, ground: float) -> float:
        """The torque [N m] for this tick from (q, v), given the hold's torque ``hold`` [N m]
        (already within the limit) and the ground's height under the foot [m]."""
        predict = self.predictor.predict
        best, chosen = predict(q, v, hold, ground), hold
        if best is not None and best.margin >= SAFE_MARGIN:
            self.last = best
            return hold
        for tau in self.torques:
            retouch = predict(q, v, tau, ground)
            if retouch is not None and (best is None or retouch.margin > best.margin):
                best, chosen = retouch, tau
        self.last = best
        return chosen
