"""The robot model's old path, kept for ``pinhop/plan/`` and ``pinhop/family.py`` (which import
it while issue 25 changes them): the model lives in :mod:`pinhop.robot.model`."""

from pinhop.robot.model import DEFAULT_URDF_PATH, NQ, Acrobot, AcrobotParams, load_acrobot

__all__ = ["DEFAULT_URDF_PATH", "NQ", "Acrobot", "AcrobotParams", "load_acrobot"]
