"""Where the phases of the cycle meet: the rest at x_eq, the lift-off by torque release, the
touchdown impact and the periodicity.

- Rest (section 5: x_eq = (theta_eq, 0), CoM above the foot): theta_ddot = 0 at rest under the
  holding torque, i.e. G1(theta_eq) = 0 and tau_hold = G2(theta_eq).
- Lift-off by torque release (DESIGN.md, Physics rules). The paper lifts off when lam_z reaches
  0 with the CoM on the line at phi_d, which needs unbounded friction (lam_x -> -m g cot phi_d
  while lam_z -> 0). Here the stance stays inside the cone up to the release and the elbow torque
  steps to the flight's first torque u_F(0), for which the pinned contact would need
  lam_z <= ``release_normal_force`` < 0 *and* the free foot accelerates upward by at least
  ``release_foot_acceleration`` (the two are independent: both modes can be consistent).
- Touchdown: the foot reaches the ground (height 0 relative to the take-off ground) at the
  planned advance, descending; the inelastic no-slip impact (section 2.1) maps the velocity,
  and its impulse must lie inside the planning cone.
- Periodicity: phase A ends at rest in the same theta_eq under tau_hold, where phase B begins.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from pinhop.plan.command import PlanSettings
from pinhop.plan.nlp import NLP
from pinhop.plan.phases import QUARTERS, Phase, PhaseFunctions, hold_where_on
from pinhop.robot.symbolic import SymbolicAcrobot

__all__ = [
    "flight_path_constraints",
    "flight_start",
    "rest_equilibrium",
    "torque_release",
    "touchdown",
]


def rest_equilibrium(
    nlp: NLP, model: SymbolicAcrobot, theta_eq: np.ndarray, torque_bound: ca.SX
) -> tuple[ca.SX, ca.SX]:
    """theta_eq and tau_hold, constrained to an equilibrium at rest with link 1 above ground."""
    th = nlp.variable("theta_eq", (2, 1), -np.inf, np.inf, theta_eq.reshape(2, 1))
    hold = nlp.variable("tau_hold", (1, 1), -np.inf, np.inf, 0.0)
    nlp.constraint("dynamics", model.stance(th, ca.DM.zeros(2), hold)[0], 0.0, 0.0)
    nlp.constraint("clearance", th[0], 0.1, math.pi - 0.1)
    nlp.constraint("torque", ca.vertcat(hold - torque_bound, -hold - torque_bound), -np.inf, 0.0)
    return th, hold


def torque_release(
    nlp: NLP, model: SymbolicAcrobot, x_lo: ca.SX, tau_flight: ca.SX, settings: PlanSettings
) -> None:
    """The torque step at the release lifts the foot off cleanly (both conditions)."""
    th, dth = x_lo[:2], x_lo[2:]
    lam = model.stance(th, dth, tau_flight)[1]
    nlp.constraint("release", lam[1], -np.inf, settings.release_normal_force)
    acc = model.flight(th, dth, tau_flight)
    foot_z_acc = -model.g - model.com_offset_accel(th, dth, acc)[1]
    nlp.constraint("release", foot_z_acc, settings.release_foot_acceleration, np.inf)


def flight_start(model: SymbolicAcrobot, x_lo: ca.SX) -> tuple[ca.SX, ca.SX]:
    """CoM position and velocity at the lift-off, relative to the foot (foot at rest)."""
    return model.com_offset(x_lo[:2]), model.com_offset_rate(x_lo[:2], x_lo[2:])


def flight_path_constraints(
    nlp: NLP,
    functions: PhaseFunctions,
    flight: Phase,
    c0: ca.SX,
    vc0: ca.SX,
    clearance: float,
    swing_height: float,
    elapsed: ca.SX | float = 0.0,
) -> None:
    """The foot above the ground until the touchdown, and above the swing profile
    4 h s (1 - s) (s the fraction of the flight, h the swing height: a foot that skims the
    ground is not a hop); elbow and tip above the clearance (at the knots, midpoints, the
    quarters of the interpolant and the extra points that are on). ``elapsed`` [s]: flight
    time before this phase's start (a re-plan in flight), so that s counts from the
    lift-off."""
    edges = np.concatenate([[0.0], np.cumsum(flight.fractions)])
    starts, widths = edges[:-1, None], flight.fractions[:, None]
    knots = np.concatenate([(starts + widths * np.array([0.0, 0.5])).ravel(), [1.0]])[1:-1]
    quarters = (starts + widths * np.array(QUARTERS)).ravel()
    X = ca.horzcat(flight.X[:, 1:-1], flight.Xq)
    fractions = ca.DM(np.concatenate([knots, quarters])).T

    def path(X: ca.SX, fractions: ca.SX | ca.DM) -> tuple[ca.SX, ca.SX]:
        """(the foot's height above the swing profile, elbow and tip heights) [m]."""
        times = flight.T * fractions
        m = X.shape[1]
        rows = functions.flight_path.map(m)(X, times, ca.repmat(c0, 1, m), ca.repmat(vc0, 1, m))
        s = (elapsed + times) / (elapsed + flight.T)
        return rows[0, :] - 4 * swing_height * s * (1 - s), rows[1:, :]

    swing, height = path(X, fractions)
    nlp.constraint("clearance", swing, 0.0, np.inf)
    nlp.constraint("clearance", height, clearance, np.inf)
    extra = flight.extra
    if extra is None:
        return
    swing, height = path(extra.X, extra.fractions)
    hold_where_on(nlp, "clearance", ca.vertcat(swing, height - clearance), extra.on)


def touchdown(
    nlp: NLP,
    model: SymbolicAcrobot,
    flight: Phase,
    c0: ca.SX,
    vc0: ca.SX,
    step: ca.SX,
    mu_c: ca.SX,
    settings: PlanSettings,
) -> tuple[ca.SX, ca.SX]:
    """Foot on the ground at x = step, descending; returns (theta_dot+, impulse) of the impact."""
    x_td, t_f = flight.X[:, -1], flight.T
    com = c0 + vc0 * t_f + ca.vertcat(0, -model.g * t_f**2 / 2)
    foot = com - model.com_offset(x_td[:2])
    nlp.constraint("dynamics", foot - ca.vertcat(step, 0.0), 0.0, 0.0)
    v_com = vc0 + ca.vertcat(0, -model.g * t_f)
    v_foot = v_com - model.com_offset_rate(x_td[:2], x_td[2:])
    nlp.constraint("touchdown", v_foot[1], -np.inf, -settings.touchdown_speed)
    dth_plus, impulse = model.impact(x_td[:2], ca.vertcat(v_foot, x_td[2:]))
    nlp.constraint("normal_force", impulse[1], 0.0, np.inf)
    cone = ca.vertcat(impulse[0] - mu_c * impulse[1], -impulse[0] - mu_c * impulse[1])
    nlp.constraint("friction", cone, -np.inf, 0.0)
    return dth_plus, impulse
