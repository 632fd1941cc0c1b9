"""Outputs and Lie derivatives against finite differences of the simulated Pinocchio dynamics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pinhop.contact.laws import stance_dynamics
from pinhop.errors import SingularityError
from pinhop.paper.outputs import (
    ComElevationOutput,
    JointOutput,
    LinearOutput,
    OutputError,
    PolynomialReference,
    affine_dynamics,
    affine_dynamics_full,
    lie_derivatives,
    output_zeroing_torque,
    stabilised_torque,
)
from pinhop.robot.model import load_acrobot

RTOL = 1e-6
STEP = 1e-3  # finite-difference step in time [s]
TORQUES = (0.0, 3.0)


@pytest.fixture(scope="module")
def robot():
    return load_acrobot()


def _outputs(robot):
    poly = PolynomialReference([1.1, 1.9, 0.6, 0.0, -1.1, 0.6])
    return {
        "h_lo": ComElevationOutput(robot, d=0.15, phi_d=math.radians(60.0)),
        "h_lo_neg_d": ComElevationOutput(robot, d=-0.3, phi_d=math.radians(75.0)),
        "h_fl": JointOutput(math.radians(30.0)),
        "joint_poly": JointOutput(poly),
        "h_tdb": LinearOutput(2.65, poly),
    }


def _states(mode, count=3):
    rng = np.random.default_rng(7 if mode == "stance" else 11)
    states = []
    for _ in range(count):
        q = np.array([0.0, 0.0, rng.uniform(1.2, 2.0), rng.uniform(-1.0, 1.0)])
        v = np.concatenate([np.zeros(2), rng.uniform(-2.0, 2.0, 2)])
        if mode == "flight":
            q[:2] = rng.uniform(-0.5, 0.5, 2)
            v[:2] = rng.uniform(-2.0, 2.0, 2)
        states.append((q, v))
    return states


def _acceleration(robot, mode, q, v, tau):
    if mode == "stance":
        return stance_dynamics(robot, q, v, tau).a
    return robot.flight_acceleration(q, v, tau)


def _output_samples(robot, output, mode, q, v, t0, tau):
    """h along the simulated trajectory at t0 + k STEP, k = -2..2 (constant torque)."""

    def rhs(_t, x):
        return np.concatenate([x[4:], _acceleration(robot, mode, x[:4], x[4:], tau)])

    x0 = np.concatenate([q, v])
    samples = {0: output.value(q, t0)}
    for sign in (1, -1):
        times = [t0 + sign * k * STEP for k in (1, 2)]
        sol = solve_ivp(
            rhs, (t0, times[-1]), x0, method="DOP853", t_eval=times, rtol=1e-13, atol=1e-13
        )
        for k, (t, x) in enumerate(zip(sol.t, sol.y.T, strict=True), start=1):
            samples[sign * k] = output.value(x[:4], t)
    return samples


def _close(actual, expected, scale):
    return abs(actual - expected) <= RTOL * max(abs(expected), scale)


@pytest.mark.parametrize("mode", ["stance", "flight"])
@pytest.mark.parametrize("name", ["h_lo", "h_lo_neg_d", "h_fl", "joint_poly", "h_tdb"])
def test_lie_derivatives_match_finite_differences_of_simulation(robot, mode, name):
    output = _outputs(robot)[name]
    t0 = 0.37
    for q, v in _states(mode):
        lie = lie_derivatives(robot, output, q, v, t0, mode)
        second = []
        for tau in TORQUES:
            h = _output_samples(robot, output, mode, q, v, t0, tau)
            first = (-h[2] + 8 * h[1] - 8 * h[-1] + h[-2]) / (12 * STEP)
            second.append((-h[2] + 16 * h[1] - 30 * h[0] + 16 * h[-1] - h[-2]) / (12 * STEP**2))
            assert _close(lie.h, h[0], 1e-3)
            assert _close(lie.Lf_h, first, 1e-2), (lie.Lf_h, first)
        gain = (second[1] - second[0]) / (TORQUES[1] - TORQUES[0])
        assert _close(lie.Lf2_h, second[0], 1e-2), (lie.Lf2_h, second[0])
        assert _close(lie.LgLf_h, gain, 1e-2), (lie.LgLf_h, gain)


@pytest.mark.parametrize("name", ["h_lo", "h_fl", "h_tdb"])
def test_output_jacobian_matches_finite_differences(robot, name):
    output = _outputs(robot)[name]
    eps = 1e-6
    for q, _ in _states("flight"):
        grad = output.jacobian(q, 0.2)
        for i in range(4):
            dq = np.zeros(4)
            dq[i] = eps
            fd = (output.value(q + dq, 0.2) - output.value(q - dq, 0.2)) / (2 * eps)
            assert abs(grad[i] - fd) <= 1e-7 * max(1.0, abs(fd))


def test_stance_affine_dynamics_match_contact_module(robot):
    for q, v in _states("stance"):
        dyn = affine_dynamics_full(robot, q, v, "stance")
        for tau in (-4.0, 0.0, 2.5):
            ref = stance_dynamics(robot, q, v, tau)
            np.testing.assert_allclose(dyn.a0 + dyn.b * tau, ref.a, rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(dyn.lam0 + dyn.lam_b * tau, ref.lam, rtol=1e-10, atol=1e-9)
        assert np.allclose(dyn.a0[:2], 0.0, atol=1e-12) and np.allclose(dyn.b[:2], 0.0)


def test_flight_affine_dynamics_match_aba(robot):
    for q, v in _states("flight"):
        a0, b = affine_dynamics(robot, q, v, "flight")
        for tau in (-4.0, 1.5):
            np.testing.assert_allclose(
                a0 + b * tau, robot.flight_acceleration(q, v, tau), rtol=1e-10, atol=1e-10
            )


@pytest.mark.parametrize("mode", ["stance", "flight"])
def test_zeroing_and_stabilised_torques_shape_hddot(robot, mode):
    output = _outputs(robot)["h_lo"]
    k1, k2 = 100.0, 20.0
    for q, v in _states(mode):
        lie = lie_derivatives(robot, output, q, v, 0.0, mode)
        a0, b = affine_dynamics(robot, q, v, mode)
        grad = output.jacobian(q, 0.0)
        drift = output.drift(q, v, 0.0)
        tau = output_zeroing_torque(robot, output, q, v, 0.0, mode)
        assert abs(grad @ (a0 + b * tau) + drift) < 1e-9
        tau = stabilised_torque(robot, output, q, v, 0.0, mode, k1, k2)
        hddot = grad @ (a0 + b * tau) + drift
        assert abs(hddot + k1 * lie.h + k2 * lie.Lf_h) < 1e-8 * max(1.0, abs(hddot))


def test_singularity_names_the_state(robot):
    output = _outputs(robot)["h_fl"]
    q = np.array([0.0, 0.0, 1.5, 0.4])
    v = np.array([0.0, 0.0, 0.3, -0.2])
    lie = lie_derivatives(robot, output, q, v, 0.0, "stance")
    with pytest.raises(SingularityError, match=r"L_g L_f h = .* at q=\["):
        output_zeroing_torque(robot, output, q, v, 0.0, "stance", min_decoupling=2 * lie.LgLf_h)


def test_bad_parameters_raise(robot):
    with pytest.raises(OutputError, match="phi_d"):
        ComElevationOutput(robot, d=0.1, phi_d=-0.2)
    with pytest.raises(OutputError, match="mode"):
        affine_dynamics(robot, np.zeros(4), np.zeros(4), "hover")
    with pytest.raises(OutputError, match="coefficients"):
        PolynomialReference([])
