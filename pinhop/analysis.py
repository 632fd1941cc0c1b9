"""Measurements the issues ask for, shared by tests, examples and benchmarks.

- :func:`perturbed_starts`: the seeded perturbed starts of the lift-off acceptance (issue 3:
  angles +-2 deg, rates +-0.1 rad/s around a nominal stance state).
- :func:`stance_friction`: the friction a stance needs before its lift-off (max |lam_x| / lam_z
  while lam_z >= 5 % of the weight, and the lam_z at which mu = 1 would first slip).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.contact import stance_dynamics
from pinhop.hybrid import Controller
from pinhop.model import Acrobot
from pinhop.trajectory import Trajectory

__all__ = ["StanceFriction", "perturbed_starts", "stance_friction"]


def perturbed_starts(
    q0: np.ndarray,
    v0: np.ndarray,
    count: int = 20,
    seed: int = 2026,
    angle: float = math.radians(2.0),
    rate: float = 0.1,
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Seeded starts around (q0, v0): both angles +-``angle`` [rad], both rates +-``rate``
    [rad/s], uniformly; the foot stays where it is, at rest."""
    rng = np.random.default_rng(seed)
    starts = []
    for _ in range(count):
        dq, dv = np.zeros(4), np.zeros(4)
        dq[2:] = rng.uniform(-angle, angle, 2)
        dv[2:] = rng.uniform(-rate, rate, 2)
        starts.append((q0 + dq, v0 + dv))
    return starts


@dataclass(frozen=True)
class StanceFriction:
    """Friction needed by a stance before its lift-off.

    Attributes:
        max_ratio_loaded: largest |lam_x| / lam_z while lam_z >= 5 % of the weight [-].
        lam_z_first_slip: lam_z where |lam_x| first exceeds lam_z (mu = 1 slips) [N], or nan.
        lead_first_slip: how long before the lift-off that happens [s], or nan.
        lam_x_at_liftoff: lam_x just before the lift-off [N].
    """

    max_ratio_loaded: float
    lam_z_first_slip: float
    lead_first_slip: float
    lam_x_at_liftoff: float


def stance_friction(
    robot: Acrobot, controller: Controller, trajectory: Trajectory, t_lo: float
) -> StanceFriction:
    """Contact force along a simulated stance [0, t_lo), finer towards the lift-off.

    Args:
        robot: the acrobot.
        controller: the stance controller (its torque, clipped to the limit, is re-evaluated).
        trajectory: the simulated ``Trajectory`` (its dense output is sampled).
        t_lo: lift-off time [s].
    """
    times = np.concatenate(
        [np.linspace(0.0, t_lo - 0.01, 200), t_lo - np.geomspace(0.01, 1e-7, 400)]
    )
    forces = []
    for t in times:
        q, v = trajectory.sample(t)
        tau = np.clip(controller.torque(t, q, v, "stance"), -robot.torque_limit, robot.torque_limit)
        forces.append(stance_dynamics(robot, q, v, tau).lam)
    lam = np.array(forces)
    loaded = lam[:, 1] >= 0.05 * robot.weight
    slipping = np.abs(lam[:, 0]) > lam[:, 1]
    first = int(np.argmax(slipping))
    return StanceFriction(
        max_ratio_loaded=float(np.max(np.abs(lam[loaded, 0]) / lam[loaded, 1])),
        lam_z_first_slip=float(lam[first, 1]) if slipping.any() else math.nan,
        lead_first_slip=float(t_lo - times[first]) if slipping.any() else math.nan,
        lam_x_at_liftoff=float(lam[-1, 0]),
    )
