"""The stance QP: contact-aware inverse dynamics of the pinned stance, its closed form where no
bound binds (:mod:`pinhop.control.qp.terms`, :mod:`pinhop.control.qp.solver`) and proxsuite where
one does (:mod:`pinhop.control.qp.proxqp`)."""

from pinhop.control.qp.solver import BOUND_NAMES, DEFAULT_LAMBDA_MIN_FRACTION, StanceQP
from pinhop.control.qp.terms import (
    QPProblem,
    QPSolution,
    SolverError,
    StanceAffine,
    TorqueInterval,
    stance_affine,
)

__all__ = [
    "BOUND_NAMES",
    "DEFAULT_LAMBDA_MIN_FRACTION",
    "QPProblem",
    "QPSolution",
    "SolverError",
    "StanceAffine",
    "StanceQP",
    "TorqueInterval",
    "stance_affine",
]
