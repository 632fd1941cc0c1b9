"""What a MuJoCo run shows beside pinhop's rigid contact: the foot's creep in stance, the stance
forces against the cone, and MuJoCo's passive real-time factor (:mod:`pinhop.sim.mujoco.plant`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import numpy as np

from pinhop.contact.laws import stance_dynamics
from pinhop.errors import SimulationError, StateError
from pinhop.robot.model import Acrobot
from pinhop.sim.mujoco.plant import MujocoPlant, _runs
from pinhop.sim.trajectory import Trajectory

__all__ = ["StanceCreep", "StanceForces", "foot_creep", "passive_speed", "stance_forces"]


@dataclass(frozen=True)
class StanceCreep:
    """The foot's horizontal motion during one stance.

    Attributes:
        t0: start of the stance [s].
        t1: end of the stance (last sample) [s].
        drift: x of the foot at t1 minus at t0 [m].
        excursion: largest |x - x(t0)| in the stance [m].
    """

    t0: float
    t1: float
    drift: float
    excursion: float


def foot_creep(traj: Trajectory) -> list[StanceCreep]:
    """The foot's drift in each stance of a trajectory (zero on pinhop's pinned contact).

    Args:
        traj: a trajectory from :func:`simulate_mujoco` (or :func:`pinhop.sim.simulate.simulate`).
    """
    creep = []
    for start, stop in _runs(traj.phase):
        if traj.phase[start] != "stance":
            continue
        x = traj.q[start:stop, 0]
        creep.append(
            StanceCreep(
                float(traj.t[start]),
                float(traj.t[stop - 1]),
                float(x[-1] - x[0]),
                float(np.abs(x - x[0]).max()),
            )
        )
    return creep


@dataclass(frozen=True)
class StanceForces:
    """MuJoCo's contact force beside Pinocchio's pinned lambda (eq. (6)) at the same states.

    Attributes:
        t: sample times [s].
        mujoco: MuJoCo's force of the ground on the robot (lam_x, lam_z) per sample [N].
        pinocchio: Pinocchio's lam at the sample's (q, v, tau) with the foot pinned [N].
    """

    t: np.ndarray
    mujoco: np.ndarray
    pinocchio: np.ndarray

    def gap(self, weight: float) -> tuple[np.ndarray, np.ndarray]:
        """(max, rms) of |mujoco - pinocchio| per axis (x, z), as fractions of ``weight``."""
        gap = np.abs(self.mujoco - self.pinocchio) / weight
        return gap.max(axis=0), np.sqrt((gap**2).mean(axis=0))


def stance_forces(robot: Acrobot, traj: Trajectory, settle: float = 0.1) -> StanceForces:
    """The stance samples of a MuJoCo run with both contact forces (:class:`StanceForces`).

    The soft contact's transients are left out: the first ``settle`` seconds of each stance (a
    touchdown's soft impact and the slow return of the pressed-in foot, whose time constant is
    about 2 timeconst dampratio^2 = 32 ms at the default solref; or a start's first loading)
    and its last sample (the step on which a torque step releases the foot: MuJoCo's contact
    still acts over it).

    Args:
        robot: the plant's robot.
        traj: a trajectory of :func:`simulate_mujoco`.
        settle: the part of each stance's start left out [s].
    """
    keep = []
    for start, stop in _runs(traj.phase):
        if traj.phase[start] == "stance":
            inside = np.arange(start, stop - 1)
            keep.append(inside[traj.t[inside] >= traj.t[start] + settle])
    index = np.concatenate(keep) if keep else np.zeros(0, dtype=int)
    pinned = np.array(
        [stance_dynamics(robot, traj.q[k], traj.v[k], float(traj.tau[k])).lam for k in index]
    ).reshape(-1, 2)
    return StanceForces(traj.t[index], traj.lam[index], pinned)


def _lowest_bound(robot: Acrobot, q: np.ndarray, v: np.ndarray, seconds: float) -> float:
    """A lower bound on the height of every point of the robot in free flight over [0, s] [m].

    The CoM follows a parabola (lowest at an end of the interval) and no point of the robot is
    farther than l1 + l2 from it.
    """
    com_z, com_vz = robot.com(q)[1], robot.com_velocity(q, v)[1]
    reach = robot.params.l1 + robot.params.l2
    return min(com_z, com_z + com_vz * seconds - 0.5 * robot.g * seconds**2) - reach


def passive_speed(
    robot: Acrobot,
    seconds: float = 10.0,
    q0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    repeats: int = 3,
) -> tuple[float, float]:
    """MuJoCo's passive real-time factor on the robot: RK4 at 1 ms, ``mj_step`` in Python.

    No controller, no contact: the start state is high enough above the ground that no point
    of the robot can reach it within ``seconds`` (the CoM's parabola minus the robot's reach
    l1 + l2, checked). The fastest of ``repeats`` runs counts (timing noise only adds).

    Args:
        robot: the robot.
        seconds: simulated time of one run [s].
        q0: start configuration (4,); default a folded posture lifted clear of the ground.
        v0: start velocity (4,); default a tumbling motion.
        repeats: timed runs.

    Returns:
        (real-time factor, microseconds per step).

    Raises:
        StateError: the robot could reach the ground from (q0, v0) within ``seconds``.
    """
    if not (math.isfinite(seconds) and seconds > 0):
        raise StateError(f"seconds={seconds}, expected a simulated time > 0 [s]")
    if not (isinstance(repeats, int) and repeats >= 1):
        raise StateError(f"repeats={repeats!r}, expected an integer >= 1")
    v = robot.check_v(np.array([0.5, 0.0, 2.0, -4.0]) if v0 is None else v0)
    q = robot.check_q(np.array([0.0, 0.0, 1.2, -1.0]) if q0 is None else q0).copy()
    lowest = _lowest_bound(robot, q, v, seconds)
    if q0 is None:  # lift the default start 1 m clear of the ground
        q[1] += 1.0 - lowest
        lowest = _lowest_bound(robot, q, v, seconds)
    if lowest <= 0.0:
        raise StateError(
            f"from q0={q}, v0={v} a point of the robot can reach the ground (z = 0) within "
            f"{seconds} s (lowest bound {lowest:.3g} m); start higher"
        )
    plant = MujocoPlant(robot, 1.0, timestep=1e-3, integrator="RK4")
    steps = round(seconds / plant.model.opt.timestep)
    best = math.inf
    model, data, step = plant.model, plant.data, mujoco.mj_step
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        data.qpos[:], data.qvel[:] = q, v
        start = time.perf_counter()
        for _ in range(steps):
            step(model, data)
        best = min(best, time.perf_counter() - start)
    if data.ncon:
        raise SimulationError(f"{data.ncon} contacts at the end of the passive run, expected 0")
    return seconds / best, 1e6 * best / steps
