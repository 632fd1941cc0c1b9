"""The optimiser's closed-form model (pinhop.robot.symbolic) against Pinocchio's: mass
matrices, stance accelerations and lam, flight accelerations, K1/K2, the CoM offset and its
rate, and the impact map, within 1e-10 on seeded random states and two parameter sets."""

from __future__ import annotations

import numpy as np
import pytest

from pinhop import AcrobotParams, load_acrobot
from pinhop.contact.laws import stance_dynamics, touchdown_impact
from pinhop.robot.symbolic import SymbolicAcrobot

TOL = 1e-10
ROBOTS = {
    "default": None,
    "odd": AcrobotParams(m1=1.3, m2=0.7, l1=0.9, l2=1.2, c1=0.4, c2=0.7, I1=0.05, I2=0.12),
}


def _states(seed: int, n: int = 100):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-3, 3, 4), rng.uniform(-5, 5, 4), rng.uniform(-50, 50)


@pytest.fixture(params=list(ROBOTS), scope="module")
def pair(request):
    params = ROBOTS[request.param]
    robot = load_acrobot() if params is None else load_acrobot(params=params)
    return robot, SymbolicAcrobot(robot)


def test_stance_dynamics_and_force(pair):
    robot, sym = pair
    for q, v, tau in _states(0):
        v[:2] = 0.0
        ref = stance_dynamics(robot, q, v, tau)
        acc, lam = sym.stance(q[2:], v[2:], tau)
        assert np.abs(np.array(acc).ravel() - ref.a[2:]).max() < TOL
        assert np.abs(np.array(lam).ravel() - ref.lam).max() < TOL
        mass = np.array(sym.stance_mass(q[2:]))
        assert np.abs(mass - robot.mass_matrix(q)[2:, 2:]).max() < TOL
        bias = np.array(sym.stance_bias(q[2:], v[2:])).ravel()
        assert np.abs(bias - robot.bias(q, v)[2:]).max() < TOL


def test_flight_dynamics_and_momentum_map(pair):
    robot, sym = pair
    for q, v, tau in _states(1):
        acc = np.array(sym.flight(q[2:], v[2:], tau)).ravel()
        assert np.abs(acc - robot.flight_acceleration(q, v, tau)[2:]).max() < TOL
        k1, k2 = np.array(sym.flight_mass(q[2:]))[0]
        assert abs(k1 - robot.K1(q)) < TOL and abs(k2 - robot.K2(q)) < TOL


def test_com_offset_and_rate(pair):
    robot, sym = pair
    for q, v, _ in _states(2):
        v[:2] = 0.0
        offset = np.array(sym.com_offset(q[2:])).ravel()
        assert np.abs(offset - (robot.com(q) - robot.foot_position(q))).max() < TOL
        rate = np.array(sym.com_offset_rate(q[2:], v[2:])).ravel()
        assert np.abs(rate - robot.com_velocity(q, v)).max() < TOL


def test_impact_map(pair):
    robot, sym = pair
    for q, v, _ in _states(3):
        ref = touchdown_impact(robot, q, v)
        dth, impulse = sym.impact(q[2:], v)
        assert np.abs(np.array(dth).ravel() - ref.v_plus[2:]).max() < TOL
        assert np.abs(np.array(impulse).ravel() - ref.impulse).max() < TOL
