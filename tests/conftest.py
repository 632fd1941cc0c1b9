"""Shared fixtures: the nominal gait plan (planned once per test session from the shipped seed)
and its 10-cycle closed-loop run at the 1 kHz control rate on mu = 1."""

from __future__ import annotations

import pytest
from shared import GAIT_CYCLES

from pinhop import load_acrobot
from pinhop.gait import run_gait
from pinhop.plan import GaitCommand, plan_gait
from pinhop.world import World


@pytest.fixture(scope="session")
def gait_robot():
    return load_acrobot()


@pytest.fixture(scope="session")
def gait_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("plans")


@pytest.fixture(scope="session")
def gait_plan(gait_robot, gait_cache):
    """The nominal cycle plan: 1.0 m per cycle at 0.3 m/s, mu = 1 (a few seconds)."""
    return plan_gait(gait_robot, GaitCommand(), cache_dir=gait_cache)


@pytest.fixture(scope="session")
def gait_result(gait_robot, gait_plan):
    """GAIT_CYCLES closed-loop cycles from x_eq on flat ground with mu = 1 in every instant."""
    return run_gait(gait_robot, gait_plan, GAIT_CYCLES, world=World(mu=1.0))
