"""The paper's lift-off (section 3): the zero dynamics, the conditions (13), the plan (d_C, x_lo,
t_f, L_d, U_dC) and the closed-loop controller.
"""

from pinhop.paper.liftoff.conditions import (
    CONDITION_EDGES,
    ConditionSolver,
    LiftoffState,
    LiftoffStates,
    condition_roots,
    solve_liftoff_conditions,
)
from pinhop.paper.liftoff.controller import LiftoffController, PathHandover
from pinhop.paper.liftoff.plan import (
    ARC_STOPS,
    EDGES,
    FAULTS,
    LiftoffArc,
    LiftoffPlan,
    LiftoffSettings,
    OffsetRange,
    SweepPoint,
    evaluate_offset,
    physical_ranges,
    plan_liftoff,
)
from pinhop.paper.liftoff.shaping import (
    LiftoffShaping,
    PredictedLiftoff,
    PredictionOptions,
    ShapedLiftoffLaw,
    ShapingSettings,
    predict_liftoff,
    shape_liftoff,
)
from pinhop.paper.liftoff.stance import StanceTerms, stance_terms
from pinhop.paper.liftoff.zero_dynamics import (
    Equilibrium,
    LiftoffTarget,
    ZeroDynamics,
    check_touchdown_posture,
    default_flight_planner,
    momentum_eq16,
)

__all__ = [
    "ARC_STOPS",
    "CONDITION_EDGES",
    "EDGES",
    "FAULTS",
    "ConditionSolver",
    "Equilibrium",
    "LiftoffArc",
    "LiftoffController",
    "LiftoffPlan",
    "LiftoffSettings",
    "LiftoffShaping",
    "LiftoffState",
    "LiftoffStates",
    "LiftoffTarget",
    "OffsetRange",
    "PathHandover",
    "PredictedLiftoff",
    "PredictionOptions",
    "ShapedLiftoffLaw",
    "ShapingSettings",
    "StanceTerms",
    "SweepPoint",
    "ZeroDynamics",
    "check_touchdown_posture",
    "condition_roots",
    "default_flight_planner",
    "evaluate_offset",
    "momentum_eq16",
    "physical_ranges",
    "plan_liftoff",
    "predict_liftoff",
    "shape_liftoff",
    "solve_liftoff_conditions",
    "stance_terms",
]
