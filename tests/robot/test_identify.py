"""Identification of the base parameters (pinhop.robot.identify) against physics.

- Equivalence: a robot with other masses, CoM offsets and inertias but the same five base
  parameters has Pinocchio's same floating-base M and h, flight accelerations, pinned-stance
  accelerations and contact force, touchdown impact and CoM offset; the total mass alone moves
  the flight and lam_z (by exactly its weight) but not the pinned stance.
- The fits on a plant that is not the model: the gait's phase B and first flight, tracked on
  the nominal model at the 1 kHz rate, recover the plant's (a, d, e1, e2) and m.
- The regression itself: on a pinned stance integrated to 1e-12 independently of pinhop's
  simulator, the stance fit's error is the trapezoid rule's alone (it falls as h^2).
- Sensor noise of the campaign's sensing category, and bad input.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pinhop import load_acrobot
from pinhop.contact.laws import touchdown_impact
from pinhop.contact.pinned import PinnedStance
from pinhop.errors import IdentificationError
from pinhop.gait import GaitController
from pinhop.gait.tuning import IDENTIFY_FLIGHT, IDENTIFY_STANCE
from pinhop.robot import identify
from pinhop.robot.identify import BaseParameters, MotionRecord, flight_mass, stance_base
from pinhop.robot.model import Acrobot, AcrobotParams
from pinhop.sim.simulate import simulate

RATE = 1000.0  # [Hz] the control rate: one sample per tick
NOISE = (math.radians(0.1), 1e-3, 0.01)
"""The campaign's sensing noise: sigma on angles [rad], positions [m], rates [rad/s]."""


def perturbed(nominal: AcrobotParams, rng: np.random.Generator) -> AcrobotParams:
    """A plant that is not the model: m1, m2 +-10 %, I1, I2 +-20 %, c1, c2 +-5 %."""
    spread = {"m1": 0.1, "m2": 0.1, "I1": 0.2, "I2": 0.2, "c1": 0.05, "c2": 0.05}
    return replace(
        nominal,
        **{k: getattr(nominal, k) * (1 + s * float(rng.uniform(-1, 1))) for k, s in spread.items()},
    )


def relative_error(fit: np.ndarray, true: np.ndarray) -> np.ndarray:
    return (np.asarray(fit) - true) / true


@pytest.fixture(scope="module")
def nominal() -> Acrobot:
    return load_acrobot()


@pytest.fixture(scope="module")
def plant_params(nominal: Acrobot) -> AcrobotParams:
    return perturbed(nominal.params, np.random.default_rng(7))


class _Recording:
    """The gait controller, its phase B and flight ticks recorded (t, theta, theta dot, tau)
    and (t, q), in a MotionRecord too."""

    def __init__(self, controller: GaitController) -> None:
        self.controller, self.record = controller, MotionRecord()
        self.stance: list[list[float]] = []
        self.flight: list[list[float]] = []

    def torque(self, t: float, q: np.ndarray, v: np.ndarray, phase: str) -> float:
        tau = self.controller.torque(t, q, v, phase)
        if phase == "stance" and self.controller.mode == "B":
            self.record.stance(t, (q[2], q[3], v[2], v[3]), tau)
            self.stance.append([t, q[2], q[3], v[2], v[3], tau])
        elif phase == "flight" and self.controller.mode == "F":
            self.record.flight(t, q.tolist())
            self.flight.append([t, *q])
        return tau

    def on_event(self, event) -> None:
        self.controller.on_event(event)


@pytest.fixture(scope="module")
def gait_record(nominal, gait_plan, plant_params):
    """The perturbed plant's phase B and first IDENTIFY_FLIGHT (80 ms) of flight, pinhop's
    sampled simulator holding the torque between 1 kHz ticks, tracked by the gait controller on
    the nominal model without its own identification (it would re-plan on the record): stance
    samples (N, 6): t, theta, theta dot, tau; flight samples (M, 5): t, q; the MotionRecord."""
    plant = load_acrobot(params=plant_params)
    controller = GaitController(nominal, gait_plan, identify=False)
    recording = _Recording(controller)
    controller.start_cycle(0.0)
    q0 = np.array([0.0, 0.0, *gait_plan.theta_eq])
    phase_b = simulate(plant, recording, q0, np.zeros(4), gait_plan.durations["B"], rate=RATE)
    controller.release(phase_b.t_end)
    _, q, v = phase_b.final
    t_end = phase_b.t_end + IDENTIFY_FLIGHT
    flight = simulate(plant, recording, q, v, t_end, t0=phase_b.t_end, rate=RATE)
    assert [e.kind for e in flight.events] == ["liftoff"]
    stance, airborne = np.array(recording.stance), np.array(recording.flight)
    # the record is what the plant felt: no torque was clipped
    assert np.max(np.abs(stance[:, 5])) < plant_params.torque_limit
    return stance, airborne, recording.record


# ---------------------------------------------------------------------------- equivalence
def test_equivalent_robot_has_the_same_dynamics(nominal):
    """BaseParameters.of(p).params(nominal) is another robot (m1, m2, c1, I1, I2 differ) with
    p's dynamics: Pinocchio's floating-base M and h (the Lagrangian is m |v_O|^2 / 2 + v_O .
    d/dt (e1 e(th1) + e2 e(th12)) + th'^T M_s th' / 2 with potential m g z_O + g (e1 sin th1 +
    e2 sin th12): the five values alone), hence the flight, the pinned stance with its lam, the
    impact and the CoM offset. Tolerance 1e-10 relative: both sides are Pinocchio's rounding
    (measured <= 1e-13)."""
    rng = np.random.default_rng(1)
    tol = 1e-10
    for _ in range(3):
        p = perturbed(nominal.params, rng)
        twin = BaseParameters.of(p).params(nominal.params)
        assert BaseParameters.of(twin).difference(BaseParameters.of(p)) < 1e-12
        assert twin.c2 == nominal.params.c2
        for name in ("m1", "m2", "c1", "I1", "I2"):  # a genuinely different robot
            assert abs(getattr(twin, name) / getattr(p, name) - 1) > 1e-4, name
        robot, other = load_acrobot(params=p), load_acrobot(params=twin)
        stance, stance_other = PinnedStance(robot), PinnedStance(other)
        for _ in range(5):
            q = np.concatenate([rng.normal(size=2), rng.uniform(-math.pi, math.pi, 2)])
            v = rng.normal(scale=3.0, size=4)
            tau = float(rng.normal(scale=10.0))
            mass = robot.mass_matrix(q)
            np.testing.assert_allclose(other.mass_matrix(q), mass, rtol=0, atol=tol * 10)
            bias = robot.bias(q, v)
            np.testing.assert_allclose(other.bias(q, v), bias, rtol=0, atol=tol * 100)
            flight = robot.flight_acceleration(q, v, tau)
            np.testing.assert_allclose(
                other.flight_acceleration(q, v, tau), flight, rtol=0, atol=tol * 100
            )
            offset = robot.com(q) - robot.foot_position(q)
            np.testing.assert_allclose(other.com(q) - other.foot_position(q), offset, atol=tol)
            impact, impact_other = touchdown_impact(robot, q, v), touchdown_impact(other, q, v)
            np.testing.assert_allclose(impact_other.v_plus, impact.v_plus, rtol=0, atol=tol * 10)
            np.testing.assert_allclose(impact_other.impulse, impact.impulse, atol=tol * 10)
            v[:2] = 0.0  # the pinned stance: foot at rest
            pinned = np.array(stance.solve(q, v, tau))  # (th1'', th2'', lam_x, lam_z)
            np.testing.assert_allclose(
                np.array(stance_other.solve(q, v, tau)), pinned, rtol=0, atol=tol * 100
            )


def test_total_mass_moves_the_flight_and_lam_but_not_the_pinned_stance(nominal):
    """Negative control: m + 10 % with (a, d, e1, e2) kept (a mass at the foot) leaves the
    pinned stance's accelerations as they were and raises lam_z by exactly the added weight
    (Newton: lam = (e1 e(th1) + e2 e(th12))'' + m g z), while the flight accelerations change
    (the foot's acceleration by O(10 %))."""
    base = BaseParameters.of(nominal.params)
    heavier = replace(base, m=1.1 * base.m)
    robot, other = nominal, load_acrobot(params=heavier.params(nominal.params))
    stance, stance_other = PinnedStance(robot), PinnedStance(other)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = np.concatenate([rng.normal(size=2), rng.uniform(-math.pi, math.pi, 2)])
        v = np.concatenate([[0.0, 0.0], rng.normal(scale=3.0, size=2)])
        tau = float(rng.normal(scale=10.0))
        pinned, pinned_other = (
            np.array(stance.solve(q, v, tau)),
            np.array(stance_other.solve(q, v, tau)),
        )
        np.testing.assert_allclose(pinned_other[:2], pinned[:2], rtol=0, atol=1e-10)
        assert pinned_other[2] == pytest.approx(pinned[2], abs=1e-10)
        assert pinned_other[3] - pinned[3] == pytest.approx(0.1 * base.m * robot.g, abs=1e-10)
        flight, flight_other = (
            robot.flight_acceleration(q, v, tau),
            other.flight_acceleration(q, v, tau),
        )
        assert np.max(np.abs(flight_other - flight)) > 1e-2 * np.max(np.abs(flight))


# ---------------------------------------------------------------------------- the fits, exact
def test_stance_fit_recovers_the_plant(gait_record, plant_params):
    """The gait's phase B on the perturbed plant gives its (a, d, e1, e2) to < 1e-4 relative
    (measured 7.3e-6): the regression is Lagrange's equations integrated exactly but for the
    trapezoid rule on 1 ms samples (the h^2 error test_stance_fit_error_is_the_quadrature
    isolates; larger here, on the gait's faster swing) and the fixed-step integrator's error
    (4 substeps a tick change the fit in the 9th digit); the torque's impulse is exact (held
    between ticks)."""
    stance, _, _ = gait_record
    true = BaseParameters.of(plant_params).as_array()[:4]
    nominal = BaseParameters.of(AcrobotParams()).as_array()[:4]
    fit = stance_base(stance[:, 0], stance[:, 1:5], stance[:, 5], plant_params.l1, 9.81)
    error = relative_error(fit, true)
    assert np.max(np.abs(error)) < 1e-4, error
    assert np.max(np.abs(relative_error(nominal, true))) > 0.02  # the plant is not the model


def test_flight_fit_recovers_the_mass(gait_record, plant_params):
    """80 ms of the first flight give m: with the plant's own (e1, e2) to < 1e-8 relative (the
    CoM's parabola is exact, only the integrator's error is left: measured 1.4e-12, 1e-14 with
    4 substeps a tick), and with the fitted ones (MotionRecord.base, the controller's route) to
    < 1e-4 (measured 7.3e-6: the stance fit's error carried over)."""
    _, airborne, record = gait_record
    true = BaseParameters.of(plant_params)
    t, q = airborne[:, 0], airborne[:, 1:]
    assert record.flight_time > IDENTIFY_FLIGHT - 2e-3
    m = flight_mass(t, q, true.e1, true.e2, 9.81)
    assert abs(m / true.m - 1) < 1e-8
    base = record.base(plant_params.l1, 9.81)
    assert base.difference(true) < 1e-4


def _pinned_samples(
    robot: Acrobot, duration: float, per_tick: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pinned stance under a sampled PD law plus two sinusoids, the torque held between
    1 kHz ticks, each tick integrated by DOP853 to 1e-12 on Pinocchio's fixed-base ABA;
    sampled ``per_tick`` times a tick. Returns t (N,), x (N, 4), the held tau (N,)."""
    arm = PinnedStance(robot, compiled=False)
    x = np.array([math.radians(70.0), math.radians(112.0), 0.0, 0.0])
    ts, xs, taus = [], [], []
    for k in range(round(duration * RATE)):
        t0 = k / RATE
        tau = (
            5.0 * math.sin(2 * math.pi * 1.3 * t0)
            + 3.0 * math.sin(2 * math.pi * 3.1 * t0)
            - 10.0 * (x[1] - math.radians(112.0))
            - 2.0 * x[3]
        )
        torque = np.array([0.0, tau])

        def rhs(_t: float, y: np.ndarray, torque: np.ndarray = torque) -> np.ndarray:
            return np.concatenate([y[2:], arm.accelerations(y[:2], y[2:], torque)])

        grid = t0 + np.arange(per_tick + 1) / (per_tick * RATE)
        sol = solve_ivp(rhs, (t0, grid[-1]), x, "DOP853", grid, rtol=1e-12, atol=1e-12)
        ts.append(grid[:-1])
        xs.append(sol.y[:, :-1].T)
        taus.append(np.full(per_tick, tau))
        x = sol.y[:, -1]
    return np.concatenate(ts), np.vstack(xs), np.concatenate(taus)


def test_stance_fit_error_is_the_quadrature(nominal):
    """On an accurately integrated pinned stance (independent of pinhop's simulator), the fit's
    error falls as h^2 with the sample spacing h (ratio 4 +- 1 per halving): the regressor is
    the integrated identity itself and the trapezoid rule its only error (any wrong coefficient
    would leave an error that does not fall): measured 1.2e-6 at 1 ms, ratios 4.00 and 4.00."""
    p = perturbed(nominal.params, np.random.default_rng(3))
    robot = load_acrobot(params=p)
    true = BaseParameters.of(p).as_array()[:4]
    errors = []
    for per_tick in (1, 2, 4):
        t, x, tau = _pinned_samples(robot, 0.6, per_tick)
        errors.append(np.linalg.norm(relative_error(stance_base(t, x, tau, p.l1, 9.81), true)))
    assert errors[0] < 1e-5, errors
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.0 < r < 5.0 for r in ratios), (errors, ratios)


# ---------------------------------------------------------------------------- sensor noise
def test_fits_under_sensor_noise(gait_record, plant_params, monkeypatch):
    """Independent Gaussian noise on every sample (0.1 deg on angles, 1 mm on the foot's
    position, 0.01 rad/s on rates), 50 seeds; the stance fit on the whole phase B and on its
    first IDENTIFY_STANCE (0.4 s, the gait controller's), m from 80 ms of flight through the
    whole phase B's e1, e2. Measured on these 50 seeds (200 others in brackets), relative
    errors of (a, d, e1, e2) [%]:

    - phase B: worst (0.58, 0.13, 1.5, 0.28) (1.8 for e1), rms (0.19, 0.06, 0.62, 0.14), mean
      within 0.06 (0.09);
    - first 0.4 s: worst (1.8, 0.48, 2.3, 1.4) (3.0 for e1), rms (0.65, 0.20, 0.82, 0.47) (0.89
      for e1), mean within 0.21 (0.23): the attenuation bias of least squares with noise in the
      regressor, which 20 ms boxcar windows made -23 to -37 % and 0.1 s boxcars -1 to -3 %;
    - m: worst 5.3 (7.7), rms 2.5 (2.7) of which a +1.9 (2.1) bias (the flight fit's moment
      column carries the angle noise).

    Asserted, from those with room for other seeds: phase B within 2 % per seed and 1 % rms,
    the 0.4 s within 4 % and 1.5 % rms, both biases within 0.5 %; m within 10 % and 3 % rms.
    The fits' residual gate is lifted here: the noise alone leaves residuals of 0.010-0.016
    (phase B) and 0.021-0.042 (0.4 s) of the right-hand side, above RESIDUAL_MAX."""
    monkeypatch.setattr(identify, "RESIDUAL_MAX", math.inf)
    stance, airborne, _ = gait_record
    true = BaseParameters.of(plant_params)
    first = stance[:, 0] <= stance[0, 0] + IDENTIFY_STANCE
    rng = np.random.default_rng(11)
    sigma_angle, sigma_position, sigma_rate = NOISE
    whole, early, mass = [], [], []
    for _ in range(50):
        t, tau = stance[:, 0], stance[:, 5]
        x = stance[:, 1:5] + np.hstack(
            [
                rng.normal(0.0, sigma_angle, (len(stance), 2)),
                rng.normal(0.0, sigma_rate, (len(stance), 2)),
            ]
        )
        fit = stance_base(t, x, tau, plant_params.l1, 9.81)
        whole.append(relative_error(fit, true.as_array()[:4]))
        fit_early = stance_base(t[first], x[first], tau[first], plant_params.l1, 9.81)
        early.append(relative_error(fit_early, true.as_array()[:4]))
        q = airborne[:, 1:] + np.hstack(
            [
                rng.normal(0.0, sigma_position, (len(airborne), 2)),
                rng.normal(0.0, sigma_angle, (len(airborne), 2)),
            ]
        )
        mass.append(flight_mass(airborne[:, 0], q, fit[2], fit[3], 9.81) / true.m - 1)
    for errors, worst, rms in ((np.array(whole), 0.02, 0.01), (np.array(early), 0.04, 0.015)):
        assert np.max(np.abs(errors)) < worst, np.max(np.abs(errors), axis=0)
        assert np.max(np.sqrt(np.mean(errors**2, axis=0))) < rms, np.mean(errors**2, axis=0)
        assert np.max(np.abs(errors.mean(axis=0))) < 0.005, errors.mean(axis=0)
    mass_errors = np.array(mass)
    assert np.max(np.abs(mass_errors)) < 0.10, np.max(np.abs(mass_errors))
    assert np.sqrt(np.mean(mass_errors**2)) < 0.03, np.sqrt(np.mean(mass_errors**2))


# ---------------------------------------------------------------------------- bad input
def test_too_few_samples_raise():
    t = np.arange(200) / RATE  # 0.2 s, less than three 0.1 s windows
    x = np.tile([1.2, 1.9, 0.5, -0.3], (200, 1))
    with pytest.raises(IdentificationError, match=r"200 stance samples over 0\.199 s.*0\.300 s"):
        stance_base(t, x, np.zeros(200), 1.0, 9.81)
    with pytest.raises(IdentificationError, match=r"0 stance samples over 0\.000 s"):
        stance_base(np.zeros(0), np.zeros((0, 4)), np.zeros(0), 1.0, 9.81)
    q = np.array([[0.0, 0.1, 1.2, 1.9], [0.01, 0.11, 1.25, 1.8], [0.02, 0.12, 1.3, 1.7]])
    with pytest.raises(IdentificationError, match="flight fit: 6 equations for 5 parameters"):
        flight_mass(np.arange(3) / RATE, q, 1.5, 0.5, 9.81)
    # (the record in pieces between pushes names its length instead)
    with pytest.raises(IdentificationError, match=r"no stance samples|stance record of 0\.000 s"):
        MotionRecord().base(1.0, 9.81)


def test_record_without_flight_raises(gait_record):
    stance, _, _ = gait_record
    record = MotionRecord()
    for t, th1, th2, w1, w2, tau in stance.tolist():
        record.stance(t, (th1, th2, w1, w2), tau)
    with pytest.raises(IdentificationError, match="no flight samples"):
        record.base(1.0, 9.81)


def test_unexcited_motion_raises(nominal):
    """The robot held at rest at its equilibrium (the gravity torque at the elbow): the
    momentum columns (a, d) vanish, the stance fit is singular; a flight that keeps its posture
    cannot tell the moment's offset from the foot's start: singular too."""
    theta = np.array([math.radians(70.5), math.radians(112.0)])
    q = np.array([0.0, 0.0, *theta])
    tau = float(nominal.gravity(q)[3])
    n = 500
    t = np.arange(n) / RATE
    x = np.tile([*theta, 0.0, 0.0], (n, 1))
    with pytest.raises(IdentificationError, match="stance fit: condition number inf"):
        stance_base(t, x, np.full(n, tau), 1.0, 9.81)
    s = np.arange(80) / RATE
    q_flight = np.tile(q, (80, 1))
    q_flight[:, 0] = 0.3 * s
    q_flight[:, 1] = 0.1 + 1.5 * s - 0.5 * 9.81 * s**2
    with pytest.raises(IdentificationError, match="flight fit: condition number"):
        flight_mass(s, q_flight, 1.5, 0.5, 9.81)


def test_non_physical_base_parameters_raise(nominal):
    """params() names what has no physical robot: d below m2 c2^2 = e2 c2 (I2 <= 0), m below
    e2 / c2 (m1 <= 0), e1 below m2 l1 (c1 <= 0), a too small (I1 <= 0)."""
    base = BaseParameters.of(nominal.params)
    c2 = nominal.params.c2
    cases = {
        "I2": replace(base, d=0.9 * base.e2 * c2),
        "m1": replace(base, m=0.9 * base.e2 / c2),
        "c1": replace(base, e1=0.9 * base.e2 / c2 * nominal.params.l1),
        "I1": replace(base, a=base.a - 2 * nominal.params.I1),
    }
    for name, bad in cases.items():
        with pytest.raises(IdentificationError, match=rf"'{name}': -?\d"):
            bad.params(nominal.params)


def test_a_torque_not_the_one_applied_is_rejected(gait_record, plant_params):
    """The record's torque 1 N m off the applied one (a motor offset): no two-link robot
    explains the motion, the residual gate names it (a scaled torque would not be: the
    dynamics are homogeneous in the base parameters and the torque)."""
    stance, _, _ = gait_record
    t, x, tau = stance[:, 0], stance[:, 1:5], stance[:, 5]
    with pytest.raises(IdentificationError, match=r"stance fit: residual 0\.\d+ of the right"):
        stance_base(t, x, tau + 1.0, plant_params.l1, 9.81)
    scaled = stance_base(t, x, 1.1 * tau, plant_params.l1, 9.81)
    true = BaseParameters.of(plant_params).as_array()[:4]
    assert np.max(np.abs(relative_error(scaled, 1.1 * true))) < 1e-4
