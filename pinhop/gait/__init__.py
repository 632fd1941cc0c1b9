"""The continuous hopping gait (paper section 5.3, Fig. 10): track the planned cycle, chain
cycles, measure each one.

A cycle is the plan's (:mod:`pinhop.plan`): phase B from rest at x_eq, the lift-off by the
plan's torque step, the flight, the touchdown impact, phase A back to x_eq, the rest; the next
cycle starts from the state the last one actually ended in (nothing is reset). The controller
(:class:`GaitController`) runs on the *model* robot and the planner's friction coefficient;
the simulator runs the *plant* on the *world* (its ground and its one mu), which the
controller is never told.

Per phase: phase B and phase A track the plan with time-varying LQR (:mod:`pinhop.control.
tracking`) through the stance QP (lam_z >= lam_min, the cone at the planner's mu, the torque
limit), phase A re-planned from a touchdown off the plan (:data:`REPLAN_THRESHOLD`); the rest
holds x_eq by LQR through the same QP; at the plan's release time the torque steps to the
flight's first torque, and the simulator's lift-off event follows (or not: a stance that still
holds after the step is recorded as a miss); the flight tracks the plan's elbow path and lands
in its posture (section 4's purpose) with its own TVLQR, the path re-timed at every tick so
that it ends at the touchdown predicted from the CoM's parabola (a launch faster or slower than
planned lands later or earlier: the posture is the plan's at the actual t_f, as section 4 asks,
not at the planned one). A lift-off off the plan (a plant that is not the model) re-plans the
flight with phase A from the measured launch (:class:`pinhop.plan.replan.FlightReplanner`: the
planned posture kept as far as a phase A to rest from there allows), and the flight is checked
against its reference at :data:`_FLIGHT_CHECKS` of it and re-planned if off (the model's flight
is not the plant's). A controller that cannot meet its purpose (an infeasible QP, a release
that does not release, a re-plan that fails) records a miss and does its best; only physical
events end a run.

A plant that is not the model is identified from the controller's own record of its motion
(:mod:`pinhop.robot.identify`: the five base parameters all the dynamics depend on) and the gait
re-planned on it: after :data:`IDENTIFY_STANCE` of the first phase B the stance's four (the
gait planned with the model's mass and a normal-force margin for its uncertainty,
:data:`MASS_PRIOR`, and the rest of phase B re-planned to its release), after
:data:`IDENTIFY_FLIGHT` of the first flight all five with the mass from the CoM's parabola (the
gait planned with the user's settings, the rest of the flight re-planned on it); each
re-plan is a miss, and a fit the model explains changes nothing.

A push (:mod:`pinhop.push`) that releases the foot in phase B, phase A or the rest starts an
*unplanned* flight (mode "unplanned", recorded as a miss), not the planned one: the elbow holds
the interrupted phase's reference angle by PD (:data:`HOLD_FREQUENCY`) unless the re-touchdown
predicted under the hold lands near the cone's edge, then takes the torque whose predicted
re-touchdown has the largest cone margin (:mod:`pinhop.control.retouch`, the ground the
take-off foot's, the plan's mu), and at its touchdown the
interrupted phase resumes from the post-impact state with the cycle clock kept: phase B and
phase A re-planned from there (also after a push the foot holds: phase B's rest to the plan's
release state, :class:`pinhop.plan.replan.PhaseBReplanner`, or with the release, the flight and
phase A, :class:`pinhop.plan.replan.TailReplanner`, released when it is due, up to
:data:`PUSHED_B_SHIFT` earlier or later, the cycle as much shorter or longer; phase A as after
the planned flight), the rest on its balance. A push that releases the
foot at the plan's torque step is taken as the lift-off; an unplanned flight airborne at a
stage's end lands first. A rest ends only back within :data:`SETTLED` of x_eq (at most
:data:`_REST_LONGEST`), so that
the next phase B starts where it was planned from.

The parts: the controller (:mod:`pinhop.gait.controller`, the mode machine and its tick) applies
what its collaborators decide — the identification (:mod:`pinhop.gait.identification`) and the
re-planning (:mod:`pinhop.gait.replanning`) — and declares its stops to the simulator through
its schedule (:mod:`pinhop.gait.schedule`). Every identification and re-plan is a job on the
simulated clock (:mod:`pinhop.gait.jobs`): it acts from the first tick after its latency, none
by default (``latency=Latency("budget")`` charges each kind its measured budget).
"""

from pinhop.gait.controller import GaitController
from pinhop.gait.identification import Identification, Identified
from pinhop.gait.metrics import CycleMetrics, GaitResult
from pinhop.gait.replanning import Decision, Replanning, Tracking
from pinhop.gait.runner import FAILURES, run_gait
from pinhop.gait.schedule import CycleRun, GaitSchedule

__all__ = [
    "FAILURES",
    "CycleMetrics",
    "CycleRun",
    "Decision",
    "GaitController",
    "GaitResult",
    "GaitSchedule",
    "Identification",
    "Identified",
    "Replanning",
    "Tracking",
    "run_gait",
]
