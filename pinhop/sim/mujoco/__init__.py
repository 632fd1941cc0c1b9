"""MuJoCo as a second plant: the robot's MJCF (:mod:`pinhop.sim.mujoco.mjcf`), the closed loop on
MuJoCo's soft contact (:mod:`pinhop.sim.mujoco.plant`) and what its runs show
(:mod:`pinhop.sim.mujoco.diagnostics`)."""

from pinhop.sim.mujoco.diagnostics import (
    StanceCreep,
    StanceForces,
    foot_creep,
    passive_speed,
    stance_forces,
)
from pinhop.sim.mujoco.mjcf import (
    DEFAULT_FOOT_RADIUS,
    DEFAULT_IMPRATIO,
    DEFAULT_SOLIMP,
    DEFAULT_SOLREF,
    DEFAULT_TIMESTEP,
    INTEGRATORS,
    PINOCCHIO_GRAVITY,
    SITES,
    ContactOptions,
    MjcfOptions,
    write_mjcf,
)
from pinhop.sim.mujoco.plant import DEFAULT_DEBOUNCE_STEPS, MujocoPlant, simulate_mujoco

__all__ = [
    "DEFAULT_DEBOUNCE_STEPS",
    "DEFAULT_FOOT_RADIUS",
    "DEFAULT_IMPRATIO",
    "DEFAULT_SOLIMP",
    "DEFAULT_SOLREF",
    "DEFAULT_TIMESTEP",
    "INTEGRATORS",
    "PINOCCHIO_GRAVITY",
    "SITES",
    "ContactOptions",
    "MjcfOptions",
    "MujocoPlant",
    "StanceCreep",
    "StanceForces",
    "foot_creep",
    "passive_speed",
    "simulate_mujoco",
    "stance_forces",
    "write_mjcf",
]
