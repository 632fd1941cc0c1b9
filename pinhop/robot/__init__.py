"""The robot: its model (the URDF on the planar floating base, its parameters;
:mod:`pinhop.robot.model`) and its identification from its own motion
(:mod:`pinhop.robot.identify`)."""

from pinhop.robot.model import DEFAULT_URDF_PATH, NQ, Acrobot, AcrobotParams, load_acrobot

__all__ = ["DEFAULT_URDF_PATH", "NQ", "Acrobot", "AcrobotParams", "load_acrobot"]
