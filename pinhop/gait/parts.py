"""What the gait's controller builds on a model and its plan (:class:`Parts`), and the work of
an identification's job, which builds them for the robot it identifies (:func:`identified`;
the controller installs them at the job's delivery).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from pinhop.control.qp.solver import StanceQP
from pinhop.control.retouch import RetouchChooser, RetouchPredictor
from pinhop.control.tracking import LQRWeights, PhaseTracker
from pinhop.gait.identification import Identified
from pinhop.gait.replanning import Replanning, Tracking
from pinhop.gait.tuning import HOLD_FREQUENCY, QP_FRICTION
from pinhop.plan.command import least_normal_force
from pinhop.plan.gait_plan import GaitPlan
from pinhop.robot.model import Acrobot

__all__ = ["Parts", "identified"]


@dataclass(frozen=True)
class Parts:
    """Everything that depends on the model and its plan: the trackers of the plan's phases,
    the re-planning, the stance QP (lam_z >= lam_min, :data:`QP_FRICTION` of the plan's cone),
    the re-touchdown chooser (:data:`HOLD_FREQUENCY`)."""

    model: Acrobot
    plan: GaitPlan
    tracking: Tracking
    flight: PhaseTracker
    phase_a: PhaseTracker
    phase_b: PhaseTracker
    replanning: Replanning
    qp: StanceQP
    retouch: RetouchChooser

    @classmethod
    def build(
        cls, model: Acrobot, plan: GaitPlan, weights: dict[str, LQRWeights], dt: float
    ) -> Parts:
        """The parts on ``model`` and ``plan``, the trackers with ``weights`` on a grid dt [s]."""
        tracking = Tracking(model, plan, weights, dt)
        flight = tracking.phase(plan, "F")
        phase_a, phase_b = tracking.phase(plan, "A"), tracking.phase(plan, "B")
        command = plan.command
        lambda_min = least_normal_force(command, model)
        replanning = Replanning(model, plan, tracking, lambda_min)
        qp = StanceQP(model, lambda_min=lambda_min, mu=QP_FRICTION * command.mu)
        retouch = RetouchChooser(RetouchPredictor(model, command.mu), HOLD_FREQUENCY)
        return cls(model, plan, tracking, flight, phase_a, phase_b, replanning, qp, retouch)


def identified(
    fit: Callable[[Acrobot, GaitPlan], Identified],
    model: Acrobot,
    plan: GaitPlan,
    weights: dict[str, LQRWeights],
    dt: float,
) -> tuple[Identified, Parts | None]:
    """An identification's work: the robot ``fit`` identifies against ``model`` and its gait
    (``plan``'s command), and the parts built on them (None if the model is kept)."""
    result = fit(model, plan)
    if result.robot is None or result.plan is None:
        return result, None
    return result, Parts.build(result.robot, result.plan, weights, dt)
