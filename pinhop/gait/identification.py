"""The gait controller's identification of the plant from its own motion: phase B's pinned stance
and the first flight's CoM parabola fitted (:mod:`pinhop.robot.identify`), and the gait re-
planned on the identified robot if the model does not explain the record
(:class:`pinhop.gait.controller.GaitController` delegates to these).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from pinhop.errors import PinhopError
from pinhop.gait.tuning import (
    IDENTIFY_RESIDUALS,
    IDENTIFY_TOLERANCE,
    MASS_PRIOR,
)
from pinhop.plan.command import PlanSettings
from pinhop.plan.planner import plan_gait
from pinhop.robot.identify import BaseParameters, MotionRecord
from pinhop.robot.model import Acrobot, load_acrobot

if TYPE_CHECKING:
    from pinhop.gait.controller import GaitController


def identify_stance(
    controller: GaitController, t: float, x: tuple[float, float, float, float]
) -> None:
    """Phase B on the robot identified from its record so far, with the model's total
    mass (the pinned stance does not tell it; :mod:`pinhop.robot.identify`): the gait planned
    for it with lam_z :data:`MASS_PRIOR` m g further above lam_min (lam_z - m g is the
    stance's four base parameters'), every controller rebuilt on it, and the rest of phase
    B re-planned from x at t [s] to its release state (:meth:`_replan_b`). The nominal
    plan's phase B comes within 1.1 N of lam_min at 0.7 s, where a plant with e1 + 3 %
    and e2 + 6 % slipped (its lam_z 1.1 N below the model's). Kept within
    :data:`IDENTIFY_TOLERANCE` of the model, or if the record identifies nothing (a
    miss)."""
    assert controller._record is not None  # called while recording
    controller._stance_due = False
    model = controller.model
    mass = model.params.m1 + model.params.m2
    try:
        base = controller._record.stance_base(model.params.l1, model.g, mass)
        if controller._explained(base, controller._record):
            return
        robot = load_acrobot(params=base.params(model.params))
    except PinhopError as error:
        controller._miss(t, f"stance identification: {error}; the model is kept")
        return
    margin = controller._settings.normal_force_margin + MASS_PRIOR * mass * model.g
    cautious = replace(controller._settings, normal_force_margin=margin)
    if not controller._adopt(t, robot, cautious, f"phase B's stance ({base}, m the model's)"):
        return
    controller._cautious = True
    controller.release_due = controller.t_mode + controller.plan.durations["B"]
    controller.cycle_end = controller.t_mode + sum(controller.plan.durations.values())
    controller._replan_b(t, np.array(x), t - controller.t_mode)


def explained(controller: GaitController, base: BaseParameters, record: MotionRecord) -> bool:
    """Whether the model explains the fit ``base`` of ``record`` (:data:`IDENTIFY_
    TOLERANCE`, :data:`IDENTIFY_RESIDUALS`)."""
    tolerance = max(IDENTIFY_TOLERANCE, IDENTIFY_RESIDUALS * record.stance_residual)
    return base.difference(BaseParameters.of(controller.model.params)) <= tolerance


def adopt(
    controller: GaitController, t: float, robot: Acrobot, settings: PlanSettings, what: str
) -> bool:
    """The gait planned for ``robot`` (the plan's command, ``settings``) and every
    controller rebuilt on it (a miss naming ``what`` was identified); False (a miss) if
    no gait is planned for it."""
    try:
        plan = plan_gait(robot, controller.plan.command, settings, diagnose=False)
    except PinhopError as error:
        controller._miss(t, f"identified {what}: {error}; the model is kept")
        return False
    controller._build(robot, plan)
    controller.identified = robot.params
    controller._miss(t, f"identified {what} from the motion; the gait re-planned on it")
    return True


def identify(
    controller: GaitController, t: float, q: np.ndarray, v: np.ndarray, torque: float
) -> None:
    """The robot identified from the record of phase B and the flight so far
    (:mod:`pinhop.robot.identify`); unless the model explains it (:meth:`_explained`; a model
    identified from the stance alone never does), the gait is re-planned for it
    (:func:`pinhop.plan.plan_gait`, the same command and settings), every controller
    rebuilt on it, and the rest of this flight re-planned with phase A on it from the
    state now (a miss). A record that identifies nothing, or a robot no gait is planned
    for, keeps the model (a miss). ``torque``: the flight's torque now."""
    record, controller._record = controller._record, None
    assert record is not None  # identify is called while recording
    model = controller.model
    try:
        base = record.base(model.params.l1, model.g)
        if controller._explained(base, record) and not controller._cautious:
            return
        robot = load_acrobot(params=base.params(model.params))
    except PinhopError as error:
        controller._miss(t, f"identification: {error}; the model is kept")
        return
    launched = controller._flight_plan
    if not controller._adopt(t, robot, controller._settings, f"{base}"):
        return
    controller._cautious = False
    # the rest of the flight re-planned on the identified robot, warm-started from the
    # flight launched, else from the identified robot's own plan (each alone failed on
    # some plants); it may need another torque now than the model's
    for start in (launched, controller.plan):
        if controller._track_flight(start) and controller._replan_flight(
            t, q, v, None, torque, may_jump=True
        ):
            return
