"""The gait's identification of the plant from its own motion, a collaborator of the
controller: phase B's pinned stance and the first flight's CoM parabola fitted
(:mod:`pinhop.robot.identify`), and the gait re-planned on the identified robot if the model
does not explain the record. It takes the record and the model and returns an
:class:`Identified` (a robot and its plan, or none, and the misses to record); the controller
(:class:`pinhop.gait.controller.GaitController`) adopts it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from pinhop.errors import PinhopError
from pinhop.gait.tuning import IDENTIFY_RESIDUALS, IDENTIFY_TOLERANCE, MASS_PRIOR
from pinhop.plan.command import PlanSettings
from pinhop.plan.gait_plan import GaitPlan
from pinhop.plan.planner import plan_gait
from pinhop.robot.identify import BaseParameters, MotionRecord
from pinhop.robot.model import Acrobot, load_acrobot

__all__ = ["Identification", "Identified"]


@dataclass(frozen=True)
class Identified:
    """What an identification decided: the ``robot`` identified and the gait ``plan``ned for
    it (both None: the model is kept), and the ``notes`` to record as misses."""

    robot: Acrobot | None = None
    plan: GaitPlan | None = None
    notes: tuple[str, ...] = ()


class Identification:
    """The record of the first phase B and flight, and the fits on it.

    Args:
        settings: the planner's settings, the user's (a robot identified from the flight is
            planned with them; one from the stance alone with a larger normal-force margin).
    """

    def __init__(self, settings: PlanSettings) -> None:
        self.record = MotionRecord()
        self.stance_due = True  # phase B's model is still to be identified
        self.cautious = False  # on a plan with the margin of the mass's prior (MASS_PRIOR)
        self._settings = settings

    def stance(self, model: Acrobot, plan: GaitPlan) -> Identified:
        """Phase B's robot identified from the record so far, with the model's total mass (the
        pinned stance does not tell it; :mod:`pinhop.robot.identify`), and the gait ``plan``'s
        command planned for it with lam_z :data:`MASS_PRIOR` m g further above lam_min
        (lam_z - m g is the stance's four base parameters'). The nominal plan's phase B comes
        within 1.1 N of lam_min at 0.7 s, where a plant with e1 + 3 % and e2 + 6 % slipped
        (its lam_z 1.1 N below the model's). The model is kept within
        :data:`IDENTIFY_TOLERANCE` of it, or if the record identifies nothing (a miss)."""
        self.stance_due = False
        mass = model.params.m1 + model.params.m2
        try:
            base = self.record.stance_base(model.params.l1, model.g, mass)
            if self.explained(model, base):
                return Identified()
            robot = load_acrobot(params=base.params(model.params))
        except PinhopError as error:
            return Identified(notes=(f"stance identification: {error}; the model is kept",))
        margin = self._settings.normal_force_margin + MASS_PRIOR * mass * model.g
        cautious = replace(self._settings, normal_force_margin=margin)
        what = f"phase B's stance ({base}, m the model's)"
        identified = self._planned(robot, plan, cautious, what)
        self.cautious = identified.plan is not None
        return identified

    def flight(self, model: Acrobot, plan: GaitPlan) -> Identified:
        """The robot identified from the record of phase B and the flight so far
        (:mod:`pinhop.robot.identify`), and the gait ``plan``'s command planned for it
        (:func:`pinhop.plan.plan_gait`, the user's settings), unless the model explains it
        (:meth:`explained`; a model identified from the stance alone never does). A record
        that identifies nothing, or a robot no gait is planned for, keeps the model (a miss).
        The identification ends with it."""
        try:
            base = self.record.base(model.params.l1, model.g)
            if self.explained(model, base) and not self.cautious:
                return Identified()
            robot = load_acrobot(params=base.params(model.params))
        except PinhopError as error:
            return Identified(notes=(f"identification: {error}; the model is kept",))
        identified = self._planned(robot, plan, self._settings, f"{base}")
        if identified.plan is not None:
            self.cautious = False
        return identified

    def explained(self, model: Acrobot, base: BaseParameters) -> bool:
        """Whether ``model`` explains the fit ``base`` of the record
        (:data:`IDENTIFY_TOLERANCE`, :data:`IDENTIFY_RESIDUALS`)."""
        tolerance = max(IDENTIFY_TOLERANCE, IDENTIFY_RESIDUALS * self.record.stance_residual)
        return base.difference(BaseParameters.of(model.params)) <= tolerance

    @staticmethod
    def _planned(robot: Acrobot, plan: GaitPlan, settings: PlanSettings, what: str) -> Identified:
        """The gait of ``plan``'s command planned for ``robot`` with ``settings`` (a miss
        naming ``what`` was identified); the model kept (a miss) if none is planned."""
        try:
            planned = plan_gait(robot, plan.command, settings, diagnose=False)
        except PinhopError as error:
            return Identified(notes=(f"identified {what}: {error}; the model is kept",))
        note = f"identified {what} from the motion; the gait re-planned on it"
        return Identified(robot, planned, (note,))
