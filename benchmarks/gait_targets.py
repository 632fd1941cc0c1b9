"""Gait targets for which the hopping cycle can close: one real hop, then phases A and B.

Run: ``python benchmarks/gait_targets.py [--targets PHI,T1,T2 ...] [--phase-b] [--elbow-rates]``
(angles in degrees, our convention: the paper's theta_td = (120, -30) deg is ours (120, 30)).

For each target set (phi_d, theta_td) it plans the lift-off (d_C, x_lo, t_f, L_d, U_dC), runs
one hop in the real Pinocchio simulation from the earliest point of U_dC (lift-off controller,
flight controller, stop at the touchdown, as ``examples/hop.py``) and prints what decides
whether the cycle closes:

- the touchdown: impulse and |Lambda_x| / Lambda_z (inside the cone for mu = 1 needs <= 1);
- the post-impact state: the momentum about the foot L_O (its rate is -m g (x_G - x_O), so a
  phase A over the foot needs L_O < 0 with the CoM behind the foot, x_G - x_O < 0), the CoM
  offset, the joint rates, the energy E above the top of the posture, E - m g rho(theta2_td),
  and the closed-form torque interval of the stance QP there (lam_z >= 5 % m g, |lam_x| <=
  0.9 lam_z, |tau| <= tau_max): empty means no elbow torque keeps the contact at that instant;
- phase A's planner (:func:`pinhop.paper.phase_a.controller.plan_phase_a`): ok with theta_eq, or the
  bounds its candidate vaults break;
- the arc U_dC phase B must reach: its start (theta, thetadot, tip height) and duration;
- with ``--phase-b``, phase B's planner (:func:`pinhop.paper.phase_b.plan.plan_phase_b`, mu = 1)
  aimed at U_dC: J, or the best J when it does not converge (slow: up to a minute a target);
- with ``--elbow-rates``, the same touchdown (posture, L and CoM velocity of the hop) landed
  with other pre-impact elbow rates (the flight controller lands with theta2dot = 0): the
  impulse ratio, the torque interval, the post-impact rates and phase A for each (an estimate:
  the impact is applied to the modified pre-impact state, no flight is simulated);
- with ``--landing-rate W``, the hop itself lands with theta2dot = W [rad/s]: over the last
  ``LANDING_WINDOW`` s of the planned flight the elbow tracks (computed torque on the flight
  dynamics) theta2_td + W T s^3 (s - 1), s = (t - t_f + T) / T, which leaves theta2 = theta2_td
  and theta2dot = W at t_f (theta1(t_f) barely moves: the rotation of a theta2 excursion
  depends on its end points only). A stand-in for a flight planner with an end-rate condition;
- with ``--phase-a-sim``, phase A (:class:`pinhop.paper.phase_a.PhaseAController`, mu = 1)
  is simulated from the touchdown for T_a + 1 s and the issue's acceptance numbers printed.

The default run prints the table quoted in the exploration report (issues 5 and 6); each
lift-off plan costs 4-15 s on one core. The positive case of that report:
``--targets 55,105,-10 --landing-rate -3 --phase-a-sim``.

Measured on the default robot (1 kg, 1 m uniform links, 80 N m elbow):

- Touchdowns of the flight as on main (theta2dot- = 0): of 118 target sets (phi_d 45-85 deg,
  theta_td (80-120, -20..90) deg), 106 have a lift-off plan and 64 a simulated touchdown (the
  others: the flight's fold breaks a limit); 35 of these land with L_O > 0 and the CoM behind the
  foot (a fall backwards; every one with phi_d >= 70 deg), 28 leave an empty torque interval (the
  impact excites the elbow, theta2dot+ = 5 to 11 rad/s, and no torque keeps lam_z >= 0 and the
  cone at once), 7 an impulse outside the cone; phase A plans for one only (phi_d 50, theta_td
  (90, 60) deg), whose impulse ratio is 1.54 (a slip at the impact).
- phi_d 55, theta_td (105, -10) deg landed with theta2dot- = -1 .. -4 rad/s: impulse ratio 0.74 ..
  0.85, L_O = -1.60, theta2dot+ 3.5 .. 5.1 rad/s, phase A plans and, simulated at mu = 1, reaches
  |x_G - x_O| < 1e-5 m, |thetadot| < 3e-5 rad/s, posture within 1e-3 deg at T_a = 4 s and holds
  it 1 s more, lam_z >= 4.9 N, |lam_x|/lam_z <= 0.83 (0 rad/s: rejected).
- Phase B to U_dC does not converge for any arc that starts at the ground (phi_d <= 70): the
  path must swing link 2 through the bottom, where the tip of a 1 m link 2 on a 1 m link 1
  meets the ground (best J 7e-4 .. 3e-2 with the tip 2 cm too low and the cone at its margin;
  9e-5 with no clearance and no margin). phi_d 75-80 at d = -0.21 m gives an arc that starts at
  rest with the tip 0.58 m up; phase B then breaks no bound (P = 0) but stalls at J = 5e-3.
"""

from __future__ import annotations

import argparse
import math
import re
import time

import numpy as np

from pinhop.contact.laws import touchdown_impact
from pinhop.control.qp.solver import StanceQP
from pinhop.control.qp.terms import stance_affine
from pinhop.errors import PinhopError
from pinhop.paper.flight.controller import FlightController
from pinhop.paper.hop import HopController
from pinhop.paper.liftoff.controller import LiftoffController
from pinhop.paper.liftoff.plan import LiftoffPlan, plan_liftoff
from pinhop.paper.liftoff.zero_dynamics import default_flight_planner
from pinhop.paper.phase_a.controller import (
    PhaseAController,
    equilibrium_theta1,
    plan_phase_a,
    pre_impact_state,
)
from pinhop.paper.phase_b.plan import plan_phase_b
from pinhop.robot.model import Acrobot, load_acrobot
from pinhop.sim.simulate import simulate
from pinhop.sim.trajectory import Event

DEFAULT_TARGETS = ("60,120,30", "50,110,0", "55,105,-10", "60,110,0", "80,120,0")
"""(phi_d, theta1_td, theta2_td) [deg], our convention; the first is the paper's."""
OFFSETS = np.arange(-0.45, 0.101, 0.025)
"""Coarse lift-off offsets d [m] (the feasible d lie in about [-0.27, -0.1] m)."""
LAMBDA_MIN_FRACTION = 0.05
FRICTION_MARGIN = 0.9
MU = 1.0
T_A = 4.0
LANDING_WINDOW = 0.1
"""Time over which the landing elbow rate is built up before t_f [s]."""
_REASONS = re.compile(
    r"(moving away|lam_z down|\|lam_x\|/lam_z up|\|tau\| up|below the ground|has no root)"
)


class _LandingRate:
    """The flight controller, except over the last ``window`` s before t_f: theta2 -> theta2_td
    with rate ``rate`` at t_f, by computed torque (see the module docstring).

    Args:
        flight: the flight controller used before the window.
        robot: the acrobot.
        theta2_td: touchdown elbow angle [rad].
        t_f: planned flight time [s].
        rate: elbow rate at t_f [rad/s].
        window: duration T of the end manoeuvre [s].
        gains: (k_p [1/s^2], k_d [1/s]) of the elbow tracking.
    """

    def __init__(
        self,
        flight: FlightController,
        robot: Acrobot,
        theta2_td: float,
        t_f: float,
        rate: float,
        window: float = LANDING_WINDOW,
        gains: tuple[float, float] = (900.0, 60.0),
    ) -> None:
        self.flight, self.robot = flight, robot
        self.theta2_td, self.t_f, self.rate, self.window, self.gains = (
            theta2_td,
            t_f,
            rate,
            window,
            gains,
        )
        self.t_liftoff: float | None = None

    def reference(self, t: float) -> tuple[float, float, float]:
        """(r, rdot, rddot) at time t [rad, rad/s, rad/s^2]."""
        T = self.window
        s = (t - self.t_liftoff - self.t_f + T) / T
        if s >= 1.0:  # touchdown later than planned: keep the rate
            return self.theta2_td + self.rate * T * (s - 1.0), self.rate, 0.0
        amplitude = self.rate * T
        return (
            self.theta2_td + amplitude * s**3 * (s - 1.0),
            amplitude * (4.0 * s**3 - 3.0 * s**2) / T,
            amplitude * (12.0 * s**2 - 6.0 * s) / T**2,
        )

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        if self.t_liftoff is None or t - self.t_liftoff < self.t_f - self.window:
            return self.flight.torque(t, q, v, phase)
        r, r_dot, r_ddot = self.reference(t)
        free = self.robot.flight_acceleration(q, v, 0.0)[3]
        per_unit = self.robot.flight_acceleration(q, v, 1.0)[3] - free
        k_p, k_d = self.gains
        return (r_ddot + k_p * (r - q[3]) + k_d * (r_dot - v[3]) - free) / per_unit

    def on_event(self, event: Event) -> None:
        if event.kind == "liftoff":
            self.t_liftoff = event.t
        self.flight.on_event(event)


def _top_energy(robot: Acrobot, theta2: float) -> float:
    """m g rho(theta2): the energy of the posture theta2 at rest with the CoM above the foot [J]."""
    q = np.array([0.0, 0.0, equilibrium_theta1(robot, theta2), theta2])
    return robot.potential_energy(q)


def _phase_a_verdict(robot: Acrobot, q: np.ndarray, v_plus: np.ndarray) -> str:
    """'ok theta_eq=(..) T_s=..' or 'no: <bounds broken by the candidate vaults>'."""
    try:
        plan = plan_phase_a(robot, q, v_plus, mu=MU, friction_margin=FRICTION_MARGIN)
    except PinhopError as error:
        return "no: " + ", ".join(sorted(set(_REASONS.findall(str(error)))))
    theta_eq = np.degrees(plan.theta_eq)
    return (
        f"ok theta_eq=({theta_eq[0]:.1f}, {theta_eq[1]:.1f}) deg T_s={plan.transition_time} s "
        f"lam_z>={plan.min_normal_force:.2f} N |lam_x|/lam_z<={plan.max_friction_ratio:.2f}"
    )


def _post_impact(robot: Acrobot, qp: StanceQP, q: np.ndarray, v_minus: np.ndarray) -> dict:
    """Impact at (q, v_minus) with the foot at the origin: impulse, L_O, rates, energy, interval."""
    q = q.copy()
    q[1] = 0.0
    impact = touchdown_impact(robot, q, v_minus, MU)
    v_plus = impact.v_plus
    interval = qp.torque_interval(stance_affine(robot, q, v_plus))
    impulse = impact.impulse
    return {
        "q": q,
        "v_plus": v_plus,
        "impulse": impulse,
        "ratio": abs(impulse[0]) / impulse[1] if impulse[1] > 0 else math.inf,
        "L_O": robot.angular_momentum_about_foot(q, v_plus),
        "x_G": float(robot.com(q)[0] - q[0]),
        "energy_gap": robot.energy(q, v_plus) - _top_energy(robot, float(q[3])),
        "interval": (interval.low, interval.high),
    }


def _format_impact(row: dict) -> str:
    low, high = row["interval"]
    interval = f"[{low:.1f}, {high:.1f}] N m" if low <= high else "empty"
    rates = row["v_plus"][2:]
    return (
        f"impulse ({row['impulse'][0]:+.2f}, {row['impulse'][1]:+.2f}) N s ratio "
        f"{row['ratio']:.2f}; L_O {row['L_O']:+.2f} kg m^2/s, x_G {row['x_G']:+.2f} m, "
        f"thetadot+ ({rates[0]:+.2f}, {rates[1]:+.2f}) rad/s, E - E_top "
        f"{row['energy_gap']:+.2f} J, tau interval {interval}"
    )


def _arc_line(robot: Acrobot, plan: LiftoffPlan) -> str:
    q, v = plan.arc.start
    return (
        f"U_dC: {plan.arc.duration:.3f} s ({plan.arc.stop}), start theta "
        f"({math.degrees(q[2]):.1f}, {math.degrees(q[3]):.1f}) deg, thetadot "
        f"({v[2]:+.2f}, {v[3]:+.2f}) rad/s, tip {robot.tip_position(q)[1]:.3f} m"
    )


def _phase_b_line(robot: Acrobot, plan: LiftoffPlan) -> str:
    started = time.perf_counter()
    try:
        result = plan_phase_b(robot, plan.arc, mu=MU)
    except PinhopError as error:
        best = re.search(r"best J = ([0-9.e+-]+)", str(error))
        found = best.group(1) if best else str(error)[:120]
        return f"phase B: no ({time.perf_counter() - started:.0f} s), best J = {found}"
    theta_eq = np.degrees(result.theta_eq)
    return (
        f"phase B: J = {result.cost:.2e}, a = {result.a:.3f}, T_b = {result.t_b:.3f} s, "
        f"theta_eq = ({theta_eq[0]:.1f}, {theta_eq[1]:.1f}) deg, x_pl at u = "
        f"{result.arc_parameter:.3f} s ({time.perf_counter() - started:.0f} s)"
    )


def _simulate_phase_a(robot: Acrobot, touchdown: Event) -> str:
    """Phase A in the simulator (mu = 1) from the post-impact state, judged at T_a and T_a + 1 s."""
    q = touchdown.q.copy()
    q[1] = 0.0
    v_plus = touchdown.info["v_plus"]
    controller = PhaseAController(robot, mu=MU)
    try:
        plan = controller.start(touchdown.t, q, v_plus)
    except PinhopError:
        return "phase A simulation: no plan"
    t0 = touchdown.t
    run = simulate(robot, controller, q, v_plus, t0 + T_A + 1.0, "stance", mu=MU, t0=t0)
    offsets = np.array([robot.com(x)[0] - x[0] for x in run.q])
    ratio = np.abs(run.lam[:, 0]) / np.maximum(run.lam[:, 1], 1e-12)
    lines = []
    for t in (t0 + T_A, run.t[-1]):
        k = min(int(np.searchsorted(run.t, t)), run.t.size - 1)
        error = np.degrees(np.abs(run.q[k, 2:] - plan.theta_eq)).max()
        lines.append(
            f"t - t_td = {run.t[k] - t0:.2f} s: |x_G - x_O| {abs(offsets[k]):.1e} m, "
            f"|thetadot| {np.abs(run.v[k, 2:]).max():.1e} rad/s, posture error {error:.1e} deg"
        )
    events = [e.kind for e in run.events] or "none"
    return (
        f"phase A simulation (mu = {MU}): events {events}; {'; '.join(lines)}; lam_z >= "
        f"{run.lam[:, 1].min():.2f} N (lam_min {controller.lambda_min:.2f}), |lam_x|/lam_z <= "
        f"{ratio.max():.2f}, |tau| <= {np.abs(run.tau).max():.1f} N m, handover at "
        f"{(controller.t_handover or math.nan) - t0:.2f} s"
    )


def _elbow_rates(robot: Acrobot, qp: StanceQP, touchdown: Event) -> None:
    """The same touchdown landed with other pre-impact elbow rates (L, CoM velocity kept)."""
    q = touchdown.q.copy()
    q[1] = 0.0
    momentum = robot.angular_momentum(q, touchdown.v)
    com_velocity = robot.com_velocity(q, touchdown.v)
    for rate in np.arange(-12.0, 12.1, 3.0):
        q_minus, v_minus = pre_impact_state(robot, q[2:], com_velocity, momentum, rate)
        if v_minus[1] >= 0.0:
            continue
        row = _post_impact(robot, qp, q_minus, v_minus)
        verdict = ""
        low, high = row["interval"]
        if row["ratio"] <= MU and low <= high:
            verdict = "; phase A " + _phase_a_verdict(robot, row["q"], row["v_plus"])
        print(f"    theta2dot- {rate:+5.1f} rad/s: {_format_impact(row)}{verdict}")


def evaluate(robot: Acrobot, qp: StanceQP, target: str, args: argparse.Namespace) -> None:
    """Plan, hop and judge one target set 'phi_d,theta1_td,theta2_td' [deg]."""
    phi_d, theta1_td, theta2_td = (float(x) for x in target.split(","))
    theta_td = (math.radians(theta1_td), math.radians(theta2_td))
    print(f"phi_d {phi_d:.0f} deg, theta_td ({theta1_td:.0f}, {theta2_td:.0f}) deg:")
    try:
        plan = plan_liftoff(robot, math.radians(phi_d), theta_td, ds=OFFSETS)
    except PinhopError as error:
        print(f"  lift-off plan: no ({str(error)[:160]})")
        return
    print(
        f"  lift-off: d_C {plan.d:+.4f} m ({plan.limit}), t_f {plan.t_f:.3f} s, L_d "
        f"{plan.desired_momentum:.3f} kg m^2/s; {_arc_line(robot, plan)}"
    )
    flight = FlightController(robot, theta_td, default_flight_planner(robot, theta_td))
    if args.landing_rate is not None:
        flight = _LandingRate(flight, robot, theta_td[1], plan.t_f, args.landing_rate)
    controller = HopController(LiftoffController(robot, plan), flight)
    q0, v0 = plan.arc.start
    try:
        hop = simulate(robot, controller, q0, v0, 3.0, mu=math.inf, stop_after=("touchdown",))
    except PinhopError as error:
        print(f"  hop: {str(error)[:160]}")
        return
    touchdown = hop.events[-1] if hop.events else None
    if touchdown is None or "v_plus" not in touchdown.info:
        print(f"  hop: ended with {[e.kind for e in hop.events]}, no touchdown")
        return
    row = _post_impact(robot, qp, touchdown.q, touchdown.v)
    error = np.degrees(touchdown.q[2:]) - (theta1_td, theta2_td)
    liftoff = hop.events[0]
    velocity = robot.com_velocity(liftoff.q, liftoff.v)
    print(
        f"  lift-off direction {math.degrees(math.atan2(velocity[1], velocity[0])):.3f} deg, "
        f"L - L_d {robot.angular_momentum(liftoff.q, liftoff.v) - plan.desired_momentum:+.1e}; "
        f"touchdown ({touchdown.kind}) after {touchdown.t - liftoff.t:.3f} s with thetadot2- "
        f"{touchdown.v[3]:+.2f} rad/s, foot zdot- {touchdown.v[1]:+.2f} m/s, posture error "
        f"({error[0]:+.3f}, {error[1]:+.3f}) deg"
    )
    print(f"  impact: {_format_impact(row)}")
    print("  phase A " + _phase_a_verdict(robot, row["q"], row["v_plus"]))
    if args.phase_a_sim and touchdown.kind == "touchdown":
        print("  " + _simulate_phase_a(robot, touchdown))
    if args.phase_b:
        print("  " + _phase_b_line(robot, plan))
    if args.elbow_rates:
        _elbow_rates(robot, qp, touchdown)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--targets", nargs="+", default=list(DEFAULT_TARGETS), help="PHI,T1,T2 in degrees"
    )
    parser.add_argument("--phase-b", action="store_true", help="also plan phase B (slow)")
    parser.add_argument("--elbow-rates", action="store_true", help="vary the landing elbow rate")
    parser.add_argument(
        "--landing-rate", type=float, default=None, help="land with this elbow rate [rad/s]"
    )
    parser.add_argument("--phase-a-sim", action="store_true", help="simulate phase A (mu = 1)")
    args = parser.parse_args(argv)
    robot = load_acrobot()
    qp = StanceQP(robot, lambda_min=LAMBDA_MIN_FRACTION * robot.weight, mu=FRICTION_MARGIN * MU)
    for target in args.targets:
        evaluate(robot, qp, target, args)


if __name__ == "__main__":
    main()
