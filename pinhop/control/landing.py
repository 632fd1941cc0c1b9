"""The landing clock: the time left to the planned touchdown from the flight's state, on the
model's ballistic CoM (the flight tracker is re-timed by it).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import Acrobot
from pinhop.robot.planar import com_coefficients

__all__ = ["LandingClock"]


class LandingClock:
    """When the flight will touch down, from the CoM's parabola (eq. (4)) and the foot's
    height below the CoM in the planned touchdown posture, on the model and the take-off
    ground's height (the controller is not told the landing ground). The CoM's height above
    the foot is alpha1 sin(theta1) + alpha2 sin(theta1 + theta2), alpha1 = (m1 c1 + m2 l1) / m
    and alpha2 = m2 c2 / m (:func:`pinhop.robot.planar.com_coefficients`; evaluated in floats:
    this runs at every flight tick).

    Args:
        model: the controller's robot.
        plan: the gait plan (its flight duration and touchdown posture).
        ground: the take-off ground's height (the foot's at the lift-off) [m].
    """

    def __init__(self, model: Acrobot, plan: GaitPlan, ground: float) -> None:
        self.alpha = com_coefficients(model.params)
        self.g = model.g
        self.duration = plan.durations["F"]
        q_td, _ = plan.touchdown_state()
        self.foot_below_com = float(model.com(q_td)[1] - model.foot_position(q_td)[1])
        self.ground = float(ground)

    def remaining(self, q: Sequence[float] | np.ndarray, v: Sequence[float] | np.ndarray) -> float:
        """Predicted time to the touchdown [s] (0 if the CoM is already that low)."""
        a1, a2 = self.alpha
        t1, t12 = float(q[2]), float(q[2] + q[3])
        height = float(q[1]) + a1 * math.sin(t1) + a2 * math.sin(t12)
        vz = float(v[1]) + a1 * math.cos(t1) * v[2] + a2 * math.cos(t12) * (v[2] + v[3])
        drop = height - self.foot_below_com - self.ground
        g = self.g
        return max((vz + math.sqrt(max(vz * vz + 2 * g * drop, 0.0))) / g, 0.0)

    def progress(
        self, s: float, q: Sequence[float] | np.ndarray, v: Sequence[float] | np.ndarray
    ) -> tuple[float, float]:
        """(time into the plan's flight, its rate per second of flight) at s [s] after the
        flight plan's start: the plan's flight stretched over s + the predicted remaining
        time."""
        rate = self.duration / max(s + self.remaining(q, v), 1e-6)
        return min(rate * s, self.duration), rate
