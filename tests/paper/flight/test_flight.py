"""Flight phase (paper section 4): reference (17), output (18), planning and the closed loop.

All closed-loop checks run in the real Pinocchio simulation (:func:`pinhop.sim.simulate.simulate`)
started in flight at a lift-off state. The nominal lift-off state is built by
:func:`ballistic_liftoff_state` (CoM at 2.5 m/s along phi_d = 60 deg, L = exact L_d).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from shared import perturbed_liftoffs

from pinhop.errors import InfeasibleError, PlanningError
from pinhop.paper.flight.controller import (
    FlightController,
    PDHoldController,
    flight_reference,
    flight_zeroing_torque,
)
from pinhop.paper.flight.maps import (
    NoTouchdownError,
    PlanarMaps,
    Theta2Path,
    UnreachablePostureError,
    flight_rotation,
    landing_time,
)
from pinhop.paper.flight.planner import FlightPlanner, ballistic_liftoff_state, exact_momentum
from pinhop.robot.model import AcrobotParams, load_acrobot
from pinhop.sim.simulate import simulate

THETA_TD = (math.radians(120.0), math.radians(30.0))  # the paper's (120, -30) deg
PHI_D = math.radians(60.0)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


@pytest.fixture(scope="module")
def planner(robot):
    return FlightPlanner(robot, THETA_TD)


@pytest.fixture(scope="module")
def liftoff(robot, planner):
    bracket = (math.radians(-70.0), math.radians(-60.0))
    return ballistic_liftoff_state(robot, math.radians(90.0), 2.5, PHI_D, bracket, planner)


class _Zeroing:
    """c_fl of eq. (18) as a controller."""

    def __init__(self, robot):
        self.robot = robot

    def torque(self, t, q, v, phase):
        return flight_zeroing_torque(self.robot, q, v, THETA_TD[1])


def _flight(robot, controller, q0, v0, t_end):
    return simulate(robot, controller, q0, v0, t_end, "flight", mu=math.inf, max_step=0.005)


def _summary(robot, traj, q0, v0):
    """Touchdown posture error, time and the physics residuals of the flight part."""
    flight = np.flatnonzero(traj.phase == "flight")
    momentum = np.array([robot.angular_momentum(traj.q[k], traj.v[k]) for k in flight])
    com = np.array([robot.com(traj.q[k]) for k in flight])
    t = traj.t[flight]
    c0, w0 = robot.com(q0), robot.com_velocity(q0, v0)
    g = robot.model.gravity.linear[2]  # [m/s^2], negative: z is up
    parabola = np.stack([c0[0] + w0[0] * t, c0[1] + w0[1] * t + 0.5 * g * t**2], -1)
    foot = traj.q[flight, 1]
    above = np.flatnonzero(foot >= 0.005)
    window = foot[above[0] : above[-1] + 1] if above.size else np.array([-1.0])
    touchdowns = traj.events_of("touchdown")
    td = touchdowns[0] if touchdowns else None
    return {
        "kinds": [e.kind for e in traj.events],
        "error_deg": None if td is None else np.degrees(td.q[2:] - np.array(THETA_TD)),
        "t_td": None if td is None else td.t,
        "rate2_td": None if td is None else float(td.v[3]),
        "momentum_rel": float(np.abs(momentum / momentum[0] - 1.0).max()),
        "com_error": float(np.abs(com - parabola).max()),
        "peak_torque": float(np.abs(traj.tau[flight]).max()),
        "saturated": bool(traj.tau_saturated[flight].any()),
        "foot_max": float(foot.max()),
        "foot_min_after_5mm": float(window.min()),
        "foot_acceleration_0": float(robot.flight_acceleration(q0, v0, traj.tau[0])[1]),
    }


# ---------------------------------------------------------------- reference (17), output (18)
def test_zero_dynamics_of_h_fl_follow_the_reference_17(robot):
    momentum = 1.7
    reference = flight_reference(robot, THETA_TD, momentum, t_f=0.4)
    k1_td = robot.K1(np.array([0.0, 0.0, *THETA_TD]))
    assert reference.rate1 == pytest.approx(momentum / k1_td, rel=1e-14)
    theta_d, rate_d = reference(0.0)
    q0 = np.array([0.0, 3.0, theta_d[0], theta_d[1]])
    v0 = np.array([0.3, 1.0, rate_d[0], rate_d[1]])
    v0[:2] -= robot.com_velocity(q0, v0) - np.array([0.3, 1.0])
    assert robot.angular_momentum(q0, v0) == pytest.approx(momentum, rel=1e-12)
    traj = _flight(robot, _Zeroing(robot), q0, v0, 0.4)
    assert traj.events == []
    theta_d, rate_d = reference(traj.t)
    assert np.abs(traj.v[:, 2] - momentum / k1_td).max() < 1e-9
    assert np.abs(traj.q[:, 3] - THETA_TD[1]).max() < 1e-9
    assert np.abs(traj.q[:, 2:] - theta_d).max() < 1e-9


# ---------------------------------------------------------------- planning pieces
def test_flight_rotation_is_affine_in_L_and_matches_quadrature(robot, planner):
    maps = PlanarMaps(robot)
    path = Theta2Path.plan(0.1, 0.4, (-1.0, 12.0, 30.0), THETA_TD[1], fold=0.5)
    a, b = flight_rotation(robot, path, 0.5, maps)

    def rate1(t, momentum):
        theta2, rate2, _ = path.evaluate(t)
        q = np.array([0.0, 0.0, 0.0, float(theta2)])
        k1, k2 = robot.K(q)
        return (momentum - k2 * float(rate2)) / k1

    for momentum in (-0.7, 0.0, 1.7):
        moving = quad(rate1, 0.1, 0.4, args=(momentum,), epsabs=1e-13, limit=200)[0]
        held = quad(rate1, 0.4, 0.5, args=(momentum,), epsabs=1e-13)[0]
        assert a * momentum + b == pytest.approx(moving + held, abs=1e-10)


def test_path_meets_its_boundary_conditions():
    path = Theta2Path.plan(0.2, 0.5, (-1.1, 12.7, 40.0), 0.52, fold=0.8)
    assert np.allclose(path(0.2), (-1.1, 12.7, 40.0), atol=1e-9)
    assert np.allclose(path(0.5), (0.52, 0.0, 0.0), atol=1e-9)
    assert np.allclose(path(0.7), (0.52, 0.0, 0.0))
    t = np.linspace(0.21, 0.49, 57)
    step = 1e-6
    _, rate, accel = path.evaluate(t)
    plus, minus = path.evaluate(t + step), path.evaluate(t - step)
    assert np.allclose((plus[0] - minus[0]) / (2 * step), rate, atol=1e-6 * np.abs(rate).max())
    assert np.allclose((plus[1] - minus[1]) / (2 * step), accel, atol=1e-6 * np.abs(accel).max())
    assert all(np.allclose(path(float(tk)), path.evaluate(tk)) for tk in t)


def test_landing_time_puts_the_foot_on_the_ground_in_theta_td(robot, liftoff):
    q0, v0 = liftoff
    t_f = landing_time(robot, q0, v0, THETA_TD)
    c0, w0 = robot.com(q0), robot.com_velocity(q0, v0)
    g = robot.model.gravity.linear[2]  # [m/s^2], negative: z is up
    com_f = c0 + w0 * t_f + np.array([0.0, 0.5 * g * t_f**2])
    q_td = np.array([0.0, 0.0, *THETA_TD])
    q_td[:2] = com_f - (robot.com(q_td) - q_td[:2])
    assert abs(q_td[1]) < 1e-12
    assert t_f > 0.3


def test_no_touchdown_is_a_clear_error(robot):
    # too slow upward: the CoM never gets as high as theta_td needs above the foot
    q = np.array([0.0, 0.0, math.radians(80.0), math.radians(150.0)])
    with pytest.raises(NoTouchdownError, match="no touchdown in that posture"):
        landing_time(robot, q, np.zeros(4), THETA_TD)


def test_exact_momentum_lands_on_theta1_td(robot, planner, liftoff):
    q0, v0 = liftoff
    assert robot.angular_momentum(q0, v0) == pytest.approx(
        exact_momentum(robot, q0, v0, THETA_TD, planner), rel=1e-10
    )
    plan = planner.plan(0.0, q0, v0)
    assert plan.theta1_f == pytest.approx(THETA_TD[0], abs=1e-9)
    assert plan.path.fold == pytest.approx(planner.nominal_path(0.0, q0, v0, plan.t_f).fold)
    assert plan.interval[0] < THETA_TD[0] - math.radians(2.0)
    assert plan.interval[1] > THETA_TD[0] + math.radians(2.0)


def test_nominal_fold_sits_fold_offset_past_the_minimum_of_A(robot, planner, liftoff):
    q0, v0 = liftoff
    t_f = landing_time(robot, q0, v0, THETA_TD)
    nominal = planner.nominal_path(0.0, q0, v0, t_f)
    minimiser = nominal.fold - planner.fold_offset

    def gain(fold):
        path = planner.nominal_path(0.0, q0, v0, t_f, fold=fold)
        return flight_rotation(robot, path, t_f)[0]

    assert gain(minimiser) < min(gain(minimiser - 1e-3), gain(minimiser + 1e-3))
    assert min(gain(f) for f in planner.fold_grid) >= gain(minimiser)


def test_unreachable_posture_is_a_clear_error(robot, planner, liftoff):
    q0, v0 = liftoff
    v = v0.copy()
    k1, k2 = robot.K(q0)
    v[2] = (1.3 * robot.angular_momentum(q0, v0) - k2 * v[3]) / k1  # far too much spin
    with pytest.raises(UnreachablePostureError, match="outside the reachable interval") as err:
        planner.plan(0.0, q0, v)
    assert err.value.interval[0] > THETA_TD[0]
    nearest = planner.plan(0.0, q0, v, strict=False)
    assert not nearest.reachable
    assert nearest.theta1_f == pytest.approx(err.value.interval[0], abs=1e-12)


def test_liftoff_needing_too_much_torque_is_a_clear_error(robot, liftoff):
    q0, v0 = liftoff
    demanding = FlightPlanner(robot, THETA_TD, liftoff_foot_acceleration=500.0)
    with pytest.raises(InfeasibleError, match="a clean lift-off"):
        demanding.plan(0.0, q0, v0)


def test_bad_planner_settings_raise(robot):
    with pytest.raises(PlanningError, match="hold_fraction"):
        FlightPlanner(robot, THETA_TD, hold_fraction=1.0)
    with pytest.raises(PlanningError, match="nominal_fold"):
        FlightPlanner(robot, THETA_TD, nominal_fold=9.0)


# ---------------------------------------------------------------- closed loop, nominal
@pytest.fixture(scope="module")
def nominal_run(robot, planner, liftoff):
    q0, v0 = liftoff
    controller = FlightController(robot, THETA_TD, planner)
    traj = _flight(robot, controller, q0, v0, 0.5)
    return controller, traj, _summary(robot, traj, q0, v0)


def test_nominal_flight_lands_in_theta_td_at_t_f(robot, nominal_run, liftoff):
    controller, _, s = nominal_run
    plan = controller.plans[0]
    print(
        f"\nnominal: L = {plan.momentum:.4f} kg m^2/s, t_f = {plan.t_f:.4f} s, reachable "
        f"theta1(t_f) in {np.degrees(plan.interval).round(3)} deg, fold {plan.path.fold:.3f} "
        f"rad; touchdown error {s['error_deg']} deg at t = {s['t_td']:.5f} s, "
        f"|theta2dot| = {abs(s['rate2_td']):.2e} rad/s, peak |tau| = {s['peak_torque']:.3f} N m"
    )
    assert s["kinds"][0] == "touchdown"
    assert np.abs(s["error_deg"]).max() < 0.2
    assert abs(s["t_td"] - plan.t_f) < 2e-3
    assert len(controller.plans) == 1


def test_nominal_flight_physics_and_limits(robot, nominal_run):
    _, _, s = nominal_run
    assert s["momentum_rel"] < 1e-8
    assert s["com_error"] < 1e-8
    assert s["foot_acceleration_0"] >= 1.0
    assert s["foot_max"] >= 0.005
    assert s["foot_min_after_5mm"] >= 0.005 - 1e-9
    assert not s["saturated"]
    assert s["peak_torque"] <= robot.torque_limit


def test_pd_hold_baseline_is_worse(robot, liftoff, nominal_run):
    q0, v0 = liftoff
    traj = _flight(robot, PDHoldController(THETA_TD[1]), q0, v0, 0.5)
    s = _summary(robot, traj, q0, v0)
    plan = nominal_run[0].plans[0]
    print(
        f"\nPD hold baseline: touchdown error {s['error_deg']} deg at t = {s['t_td']:.4f} s "
        f"(planned t_f {plan.t_f:.4f} s), peak |tau| = {s['peak_torque']:.2f} N m"
    )
    assert np.abs(s["error_deg"]).max() > 10 * np.abs(nominal_run[2]["error_deg"]).max()


# ---------------------------------------------------------------- perturbed lift-offs
def testperturbed_liftoffs_land_within_1_deg(robot, planner, liftoff):
    rows = []
    for q, v in perturbed_liftoffs(robot, liftoff):
        verdict = planner.plan(0.0, q, v, strict=False)
        controller = FlightController(robot, THETA_TD, planner, strict=False)
        s = _summary(robot, _flight(robot, controller, q, v, verdict.t_f + 0.02), q, v)
        assert s["kinds"][0] == "touchdown"
        rows.append((verdict.reachable, np.abs(s["error_deg"]).max(), s, verdict))
    errors = np.array([r[1] for r in rows])
    print(
        "\nperturbed lift-offs: reachable | max posture error [deg] | t_td - t_f [ms] | "
        "foot min after 5 mm [m]"
    )
    for reachable, error, s, verdict in rows:
        print(
            f"  {reachable!s:5} {error:8.4f} {1e3 * (s['t_td'] - verdict.t_f):+8.3f} "
            f"{s['foot_min_after_5mm']:.4f}   interval "
            f"{np.degrees(verdict.interval).round(2)}"
        )
    print(
        f"  within 1 deg: {(errors < 1.0).sum()}/20, median {np.median(errors):.4f}, max "
        f"{errors.max():.4f} deg; min foot clearance after 5 mm "
        f"{min(r[2]['foot_min_after_5mm'] for r in rows):.4f} m"
    )
    assert (errors < 1.0).sum() >= 18
    for reachable, error, s, _ in rows:
        if reachable:
            assert error < 1.0
        assert s["momentum_rel"] < 1e-8
        assert not s["saturated"]
        assert s["foot_acceleration_0"] >= 1.0


# ---------------------------------------------------------------- re-planning mid-flight
class _Shifted:
    """A controller whose clock runs ``offset`` ahead of the simulator's."""

    def __init__(self, controller, offset):
        self.controller = controller
        self.offset = offset

    def torque(self, t, q, v, phase):
        return self.controller.torque(t + self.offset, q, v, phase)


def test_mid_flight_kick_is_corrected_by_replanning(robot, planner, liftoff):
    q0, v0 = liftoff
    controller = FlightController(robot, THETA_TD, planner)
    first = _flight(robot, controller, q0, v0, 0.12)
    q, v = first.q[-1].copy(), first.v[-1].copy()
    v[2] += 0.02 * robot.angular_momentum(q, v) / robot.K1(q)  # +2 % angular momentum
    v[:2] += np.array([0.05, -0.05])
    second = _flight(robot, _Shifted(controller, 0.12), q, v, 0.5)
    touchdown = second.events_of("touchdown")[0]
    error = np.degrees(touchdown.q[2:] - np.array(THETA_TD))
    replanned = controller.plans[-1]
    print(
        f"\nkick at 0.12 s: {len(controller.plans)} plans, re-planned interval "
        f"{np.degrees(replanned.interval).round(3)} deg, touchdown error {error} deg"
    )
    assert len(controller.plans) >= 2
    assert replanned.reachable
    assert np.abs(error).max() < 0.2
    assert abs(touchdown.t + 0.12 - replanned.t_f) < 2e-3


def test_a_new_flight_after_a_stance_gets_a_new_plan(robot, planner, liftoff):
    q0, v0 = liftoff
    controller = FlightController(robot, THETA_TD, planner)
    controller.torque(0.0, q0, v0, "flight")
    controller.torque(0.6, q0, np.zeros(4), "stance")
    controller.torque(1.0, q0, v0, "flight")  # a later lift-off, without on_event
    assert len(controller.plans) == 2
    assert controller.plan.path.t0 == 1.0
    assert controller.plan.t_f == pytest.approx(1.0 + controller.plans[0].t_f, abs=1e-12)


def test_compare_with_the_paper(robot, nominal_run):
    plan = nominal_run[0].plans[0]
    k1_td = robot.K1(np.array([0.0, 0.0, *THETA_TD]))
    paper_turn = math.degrees(2.41 * 0.71 / k1_td)
    print(
        f"\npaper: L = 2.41 kg m^2/s, t_f = 0.71 s, theta_td = (120, -30) deg (its sign); ours: "
        f"L = {plan.momentum:.3f} kg m^2/s, t_f = {plan.t_f:.3f} s, theta_td = (120, +30) deg. "
        f"On our robot the paper's L t_f would turn theta1 by {paper_turn:.0f} deg on (17) "
        f"(K1(theta2_td) = {k1_td:.3f} kg m^2): its robot must have a larger inertia."
    )
    assert 0.3 < plan.t_f < 0.71
    assert 0.0 < plan.momentum < 2.41


def test_replanning_absorbs_a_model_mismatch(robot, liftoff):
    """The controller's model has a 5 % heavier link 2 than the simulated robot."""
    q0, v0 = liftoff
    model = load_acrobot(params=AcrobotParams(m2=1.05, torque_limit=robot.torque_limit))
    errors = {}
    for name, period in (("re-planning", 0.01), ("no re-planning", math.inf)):
        controller = FlightController(
            model, THETA_TD, FlightPlanner(model, THETA_TD), check_period=period, strict=False
        )
        traj = _flight(robot, controller, q0, v0, 0.6)
        touchdown = traj.events_of("touchdown")[0]
        errors[name] = np.degrees(touchdown.q[2:] - np.array(THETA_TD))
        print(f"\nmodel m2 +5 %, {name}: {len(controller.plans)} plans, error {errors[name]} deg")
    assert np.abs(errors["re-planning"]).max() < 0.3
    assert np.abs(errors["no re-planning"]).max() > 1.0
