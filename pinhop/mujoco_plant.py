"""The MuJoCo plant's old path, kept for the README's documented
``pinhop.mujoco_plant.simulate_mujoco``: the plant lives in :mod:`pinhop.sim.mujoco`."""

from pinhop.sim.mujoco import (
    DEFAULT_DEBOUNCE_STEPS,
    MujocoPlant,
    StanceCreep,
    StanceForces,
    foot_creep,
    passive_speed,
    simulate_mujoco,
    stance_forces,
)

__all__ = [
    "DEFAULT_DEBOUNCE_STEPS",
    "MujocoPlant",
    "StanceCreep",
    "StanceForces",
    "foot_creep",
    "passive_speed",
    "simulate_mujoco",
    "stance_forces",
]
