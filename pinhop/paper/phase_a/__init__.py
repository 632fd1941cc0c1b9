"""The paper's phase A after touchdown (section 5.2.2), on its ideal contact and through the
stance QP.
"""

from pinhop.paper.phase_a.controller import (
    DEFAULT_TRANSITION_TIMES,
    BalanceController,
    PhaseAController,
    PhaseAPlan,
    Theta2Curve,
    balance_gain,
    collocated_rhs,
    equilibrium_theta1,
    plan_phase_a,
    pre_impact_state,
)

__all__ = [
    "DEFAULT_TRANSITION_TIMES",
    "BalanceController",
    "PhaseAController",
    "PhaseAPlan",
    "Theta2Curve",
    "balance_gain",
    "collocated_rhs",
    "equilibrium_theta1",
    "plan_phase_a",
    "pre_impact_state",
]
