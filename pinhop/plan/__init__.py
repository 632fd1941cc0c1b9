"""The whole hopping cycle as one trajectory optimisation (CasADi + IPOPT).

:func:`plan_gait` turns a :class:`GaitCommand` (step per cycle, average speed, friction) into a
:class:`GaitPlan`: phase B from rest at x_eq, the lift-off by torque release, the flight, the
touchdown impact, phase A back to rest at x_eq one step further on.
"""

from pinhop.plan.command import OBJECTIVES, GaitCommand, PlanSettings
from pinhop.plan.dense import check_plan
from pinhop.plan.diagnose import InfeasibleCommandError, largest_step
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.margins import TOLERANCES, Limits, PlanCheck
from pinhop.plan.planner import plan_gait

__all__ = [
    "OBJECTIVES",
    "TOLERANCES",
    "GaitCommand",
    "GaitPlan",
    "InfeasibleCommandError",
    "Limits",
    "PlanCheck",
    "PlanSettings",
    "check_plan",
    "largest_step",
    "plan_gait",
]
