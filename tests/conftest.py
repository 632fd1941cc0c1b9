"""Shared fixtures: the nominal gait plan (planned once per test session) and its 10-cycle run."""

from __future__ import annotations

import pytest

from pinhop import load_acrobot
from pinhop.gait import GaitTargets, plan_cycle, run_gait

GAIT_CYCLES = 10


@pytest.fixture(scope="session")
def gait_robot():
    return load_acrobot()


@pytest.fixture(scope="session")
def gait_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("plans")


@pytest.fixture(scope="session")
def gait_plan(gait_robot, gait_cache):
    """The nominal cycle plan (cold: about 15 s on one core)."""
    return plan_cycle(gait_robot, GaitTargets(), cache_dir=gait_cache)


@pytest.fixture(scope="session")
def gait_result(gait_robot, gait_plan):
    """GAIT_CYCLES closed-loop cycles from x_eq in the real Pinocchio simulation."""
    return run_gait(gait_robot, gait_plan, GAIT_CYCLES)
