"""The robot: its model (the URDF on the planar floating base, its parameters;
:mod:`pinhop.robot.model`), the closed-form combinations of its parameters (first moments, CoM
coefficients, stance and flight inertia, K1/K2; :mod:`pinhop.robot.planar`), its closed form
for the optimiser (:mod:`pinhop.robot.symbolic`) and its identification from its own motion
(:mod:`pinhop.robot.identify`)."""

from pinhop.robot.model import DEFAULT_URDF_PATH, NQ, Acrobot, AcrobotParams, load_acrobot

__all__ = ["DEFAULT_URDF_PATH", "NQ", "Acrobot", "AcrobotParams", "load_acrobot"]
