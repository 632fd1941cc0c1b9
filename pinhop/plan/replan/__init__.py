"""Re-planning from the state the plant actually reached: phase A from the post-impact state
(section 5's phase A), and the flight with phase A from the lift-off state (section 4).

Phase A ends at rest at the unstable equilibrium x_eq, and its approach is sensitive: a small
error of the post-impact state costs large corrections along the nominal path (the
finite-horizon LQR's cost-to-go of a 0.01 rad error in theta1 at the start of the nominal phase
A is about 3.5 times that of the balance at x_eq). So at a touchdown off the plan (by more than
:data:`pinhop.gait.tuning.REPLAN_THRESHOLD`) the controller re-plans phase A alone, from the
measured post-impact state to rest at the plan's theta_eq under tau_hold, with the cycle's stance
constraints (lam_z >= lam_min, the cone, clearance, torque and speed bounds) and a free
duration that ends before the cycle's planned end (the rest absorbs the difference, so the
cycle keeps its time), warm started from the nominal phase A; the tracking then starts on its
path. One NLP is built per robot and settings and kept.

A lift-off off the plan (a plant that is not the model launches with another CoM velocity and
angular momentum) is answered earlier, by :class:`FlightReplanner`: the rest of the flight and
phase A are re-planned together from the measured lift-off state (the CoM on its exact
parabola from the measured CoM position and velocity, L conserved, eq. (7)), through the
touchdown impact, to rest at theta_eq, with the cycle's flight and stance constraints. The
nominal touchdown posture alone is not enough then: with another L the same posture leaves
another post-impact rate (on the m2 + 5 % plant, +0.53 rad/s in theta1dot, from which no phase A
exists). The re-plan keeps the planned posture as a penalty (:data:`POSTURE_WEIGHT`), gives it
up as far as a phase A to rest needs, and leaves the landing spot (the step) free.

A push in phase B (issue 11) leaves phase B's TVLQR a theta1 error it lets grow (0.008 ->
0.117 rad by the release on a 0.41 N s push), and the plan's torque step at the release then
slips the foot or does not release it. :class:`PhaseBReplanner` re-plans the rest of phase B
from the measured stance state to the plan's release state, with the stance constraints and a
remaining time free within bounds: the plan's torque step then releases as planned (the
release conditions hold on the plan's lift-off state and flight torque) and the flight and
phase A stay the plan's. Where that does not exist (a push late in phase B, or one that slowed
theta1 too much), :class:`TailReplanner` re-plans the tail of the cycle: the rest of phase B,
the torque release (both conditions of :func:`pinhop.plan.junctions.torque_release`) at a free
lift-off state, the flight to the touchdown at the command's step near the planned posture
(within :data:`_TRUST`, the posture penalised as in the flight re-plan), and phase A to rest.
On the campaign's first 40 phase-B pushes the first converged in 15-57 iterations, the tail in
27-62 (0.2-6 s here, on a shared machine).
"""

from pinhop.plan.replan.problems import (
    B_ITERATIONS,
    LEAST_LEFT,
    POSTURE_WEIGHT,
    REPLAN_ITERATIONS,
    TAIL_ITERATIONS,
)
from pinhop.plan.replan.replanners import (
    FlightReplanner,
    PhaseAReplanner,
    PhaseBReplanner,
    TailReplanner,
)

__all__ = [
    "B_ITERATIONS",
    "LEAST_LEFT",
    "POSTURE_WEIGHT",
    "REPLAN_ITERATIONS",
    "TAIL_ITERATIONS",
    "FlightReplanner",
    "PhaseAReplanner",
    "PhaseBReplanner",
    "TailReplanner",
]
