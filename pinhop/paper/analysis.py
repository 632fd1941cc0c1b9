"""Measurements the issues ask for, shared by tests, examples and benchmarks.

- :func:`perturbed_starts`: the seeded perturbed starts of the lift-off acceptance (issue 3:
  angles +-2 deg, rates +-0.1 rad/s around a nominal stance state).
- :func:`stance_friction`: the friction a stance needs before its lift-off (max |lam_x| / lam_z
  while lam_z >= 5 % of the weight, and the lam_z at which mu = 1 would first slip).
- :func:`liftoff_outcome`: how a simulated lift-off meets section 3's targets A and B (its
  direction and angular momentum) and whether it was clean.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pinhop.contact.laws import stance_dynamics
from pinhop.errors import PinhopError
from pinhop.paper.flight.planner import FlightPlanner, exact_momentum
from pinhop.robot.model import Acrobot
from pinhop.sim.hybrid import Controller
from pinhop.sim.trajectory import Trajectory

__all__ = ["StanceFriction", "liftoff_outcome", "perturbed_starts", "stance_friction"]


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


def liftoff_outcome(
    robot: Acrobot,
    trajectory: Trajectory,
    phi_d: float,
    theta_td: tuple[float, float],
    planner: FlightPlanner,
) -> tuple[float, float, bool] | None:
    """How the first lift-off of ``trajectory`` meets section 3's targets.

    Args:
        robot: the simulated robot.
        trajectory: a stance that lifts off (and may touch down again).
        phi_d: the desired lift-off direction [rad] (target A).
        theta_td: the touchdown posture whose exact L_d is target B [rad].
        planner: the flight planner that defines L_d (:func:`exact_momentum`).

    Returns:
        (direction error [deg], relative L error, clean), or None without a consistent
        lift-off or a defined L_d. Clean: the free foot accelerates upward at the lift-off,
        rises above 5 mm before any touchdown, the stance torque never saturated and lam_z
        stayed positive before the lift-off.
    """
    liftoffs = trajectory.events_of("liftoff")
    kinds = [e.kind for e in trajectory.events]
    if not liftoffs or "inconsistent_liftoff" in kinds:
        return None
    event = liftoffs[0]
    velocity = robot.com_velocity(event.q, event.v)
    direction = math.degrees(math.atan2(velocity[1], velocity[0]) - phi_d)
    try:
        desired = exact_momentum(robot, event.q, event.v, theta_td, planner)
    except PinhopError:
        return None
    momentum = robot.angular_momentum(event.q, event.v)
    stance = trajectory.t <= event.t
    touchdowns = trajectory.events_of("touchdown")
    end = touchdowns[0].t if touchdowns else trajectory.t[-1]
    flight = (trajectory.t > event.t) & (trajectory.t < end)
    clean = bool(
        event.info["foot_acceleration"][1] > 0.0
        and trajectory.q[flight, 1].max(initial=0.0) > 0.005
        and not trajectory.tau_saturated[stance].any()
        and np.all(trajectory.lam[trajectory.t < event.t - 1e-9, 1] > 0.0)
    )
    return direction, (momentum - desired) / desired, clean
