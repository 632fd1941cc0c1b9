"""The paper's phase B (section 5.2.1): the backward shooting from the take-off state to x_eq, its
plan and controller.
"""

from pinhop.paper.phase_b.controller import PhaseBController
from pinhop.paper.phase_b.plan import PhaseBPlan, plan_phase_b
from pinhop.paper.phase_b.shooting import (
    PAPER_REFERENCE,
    PHASE_B_LAMBDA_MIN_FRACTION,
    ReducedStance,
    TakeoffArc,
    TakeoffPoint,
    paper_reference_rate,
    reference_coefficients,
)

__all__ = [
    "PAPER_REFERENCE",
    "PHASE_B_LAMBDA_MIN_FRACTION",
    "PhaseBController",
    "PhaseBPlan",
    "ReducedStance",
    "TakeoffArc",
    "TakeoffPoint",
    "paper_reference_rate",
    "plan_phase_b",
    "reference_coefficients",
]
