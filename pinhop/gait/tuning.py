"""The gait controller's tuned constants, each with the measurement that set it (:mod:`pinhop.gait`
describes the controller they tune).
"""

from __future__ import annotations

import math

from pinhop.control.tracking import LQRWeights

_RELEASE_GRACE = 0.02  # [s] a release that has not lifted off after this is a miss
_REST_MIN = 0.1  # [s] least rest a re-planned phase A leaves before the cycle's end
_FLIGHT_CHECKS = (0.3, 0.6)
"""Fractions of the planned flight after the lift-off where the flight is checked against its
reference and re-planned if off (the model's flight is not the plant's)."""
SETTLED = (math.radians(1.0), 0.1)
"""A rest is over when the state is within these of x_eq (each angle [rad], each rate [rad/s]):
a plant that is not the model balances off the model's x_eq (m2 + 5 %: 0.27 deg and 0.98 deg
off after 2.5 s of rest), so :data:`REPLAN_THRESHOLD` would hold it at rest to the cap."""
_REST_LONGEST = 1.8
"""A rest is prolonged until the state is back within :data:`SETTLED` of x_eq (the
next phase B starts from rest at x_eq), by at most until the cycle has lasted this many
planned cycle times (the campaign's rule fails a cycle longer than 2; the rest's LQR halves
an error in about 0.25 s)."""
PUSHED_B_SHIFT = 0.5
"""[s] a phase B re-planned after a push releases at most this much earlier or later than due
(at least :data:`pinhop.plan.replan.LEAST_LEFT` after the re-plan), the cycle shortened or
prolonged as much: the pushes measured wanted 0.13-0.2 s earlier (those that slowed theta1)
to 0.5 s later."""
_AFTER_PUSH = 1e-6
"""[s] the schedule (:mod:`pinhop.gait.schedule`) ends a phase B piece this long after a
push, so that the next one runs to the release its re-plan made due (the torque of the last
tick held across the push)."""
_PUSHED_A_LONGEST = 2.0
"""A phase A re-planned after a push may last this many planned phase A durations (20 seeded
pushes in phase A: 12 survive with 1, 14 with 2; the cycle stays within _REST_LONGEST)."""
PHASE_A_MARGINS: tuple[tuple[float | None, float | None], ...] = (
    (3.0, None),
    (None, None),
    (None, 0.005),
    (None, 0.002),
)
"""The margins a phase A re-plan keeps, (normal-force margin [N], clearance [m]) with None for
the plan's, tried in turn (each first within the cycle's time, then as long as a pushed phase
A, :data:`_PUSHED_A_LONGEST`):

- lam_z at least 3 N above lam_min (the nominal phase A keeps 5 N; a re-plan that keeps only
  the plan's 1 N drove lam_z to 2 N in a fast swing of link 2 after a 1.3 cm step down, where a
  1 ms held torque moved lam_x by more than the cone's margin, and the foot slipped);
- the plan's margins;
- the elbow and tip 5 mm, then 2 mm, above the ground (a miss): after a touchdown a few degrees
  late (a 2 cm step down lands 2.6 deg late in theta1, the tip already swinging down at 3 m/s
  12 cm above the ground) no phase A keeps the plan's 2 cm; one from a 1.5 cm step down keeps
  5 mm, one from a 2 cm step down 2 mm.
"""
QP_FRICTION = 0.95
"""The stance QP keeps |lam_x| <= QP_FRICTION mu lam_z: the torque is held between ticks and lam
drifts, so an optimum on the cone itself (where a push drives it) slips before the next tick
(measured on 20 pushes in phase A: 1 of 20 survived at 1.0, 6 at 0.95, 5 at 0.9 and 0.8; the
nominal gait stays below 0.72)."""
HOLD_FREQUENCY = 30.0
"""[rad/s] natural frequency of the elbow's critically damped PD hold in an unplanned flight
(its gains scaled by the elbow's effective inertia in flight, 1 / (M^-1)_22). Measured on the
13 pushes that release the foot among 20 seeded in phase B and 20 in phase A: 1 survives with
this hold, 2 with zero torque, 1 with the flight tracker at its start (the flights last 1-30
ms; the re-touchdown's impulse, in the cone or not, decides). With the re-touchdown's choice of
torque (:class:`pinhop.control.retouch.RetouchChooser`), of the 35 pushes that release the foot
among 40 seeded in phase B and 40 in phase A, 33 re-touch inside the cone (25 with the hold
alone); the two that do not come back within 0.3 ms, before the first tick."""
IDENTIFY_FLIGHT = 0.08
"""[s] of the first flight recorded before the robot is identified (with phase B's record):
the CoM's parabola gives the total mass (:func:`pinhop.robot.identify.flight_mass`)."""
IDENTIFY_STANCE = 0.4
"""[s] of the first phase B recorded before the stance QP's robot is identified
(:meth:`pinhop.gait.identification.Identification.stance`)."""
MASS_PRIOR = 0.1
"""The model's total mass is believed within this fraction of the plant's: a phase B on a
robot identified from the stance alone keeps lam_z this many times m g further above lam_min."""
IDENTIFY_TOLERANCE = 1e-3
"""An identified robot whose base parameters are all within this relative difference of the
model's keeps the model (the fit of the model's own motion is within 1e-5; plants 0.5-1 % off
slipped in phase B on the nominal model), or within :data:`IDENTIFY_RESIDUALS` times the
fit's relative residual, a difference the two-link model does not explain either."""
IDENTIFY_RESIDUALS = 3.0
"""On MuJoCo's soft contact and 1 cm foot sphere (a plant the pinned stance models only
approximately) the model's own robot fits 0.25 % off with a residual of 0.19 %, and
re-planning on that fit cost a phase A re-plan of 2.8 s."""
REPLAN_THRESHOLD = (math.radians(0.1), 0.02)
"""A post-impact state within these of the nominal phase A's start (each angle [rad], each
rate [rad/s]) keeps the nominal phase A: the nominal gait's touchdowns are within 0.04 deg and
0.005 rad/s, and their re-plans changed no metric while costing half the run's time."""


# chosen on the nominal gait (tracking to ~1e-4 rad with the plant = model); phase A's rate
# weight 200 (was 20) on the m2 + 5 % plant: with 20 its theta2dot error reached 1 rad/s within
# 75 ms of the touchdown and the stance slipped; the nominal metrics are unchanged
_DEFAULT_WEIGHTS = {
    "B": LQRWeights(angles=2000.0, rates=20.0, torque=0.01, terminal=100.0),
    "F": LQRWeights(angles=2000.0, rates=20.0, torque=0.01, terminal=1000.0),
    "A": LQRWeights(angles=2000.0, rates=200.0, torque=0.01, terminal=100.0),
    "rest": LQRWeights(angles=2000.0, rates=20.0, torque=0.01),
}
