"""Gait plumbing that does not need a closed cycle: targets, cache keys, sub-phase labels.

The closed-loop acceptance of issue 6 (10 cycles) waits for phases A and B to connect on the
gait's own touchdown and lift-off arc (see the issue notes)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pinhop import AcrobotParams, load_acrobot
from pinhop.errors import PlanningError
from pinhop.gait import GaitTargets, _cache_key, sub_phase_labels
from pinhop.simulate import simulate


def test_targets_reject_bad_values():
    with pytest.raises(PlanningError, match=r"phi_d=190\.00 deg"):
        GaitTargets(phi_d=math.radians(190.0))
    with pytest.raises(PlanningError, match="mu=0"):
        GaitTargets(mu=0)
    with pytest.raises(PlanningError, match="t_hold=-1"):
        GaitTargets(t_hold=-1)


def test_cache_key_follows_targets_and_robot():
    robot = load_acrobot()
    key = _cache_key(robot, GaitTargets())
    assert key == _cache_key(load_acrobot(), GaitTargets())
    assert key != _cache_key(robot, GaitTargets(phi_d=math.radians(60.0)))
    assert key != _cache_key(load_acrobot(params=AcrobotParams(m2=1.1)), GaitTargets())


def test_sub_phase_labels_mark_flight_and_schedule():
    robot = load_acrobot()

    class Passive:
        def torque(self, t, q, v, phase):
            return 0.0

    traj = simulate(robot, Passive(), np.array([0, 0.3, 1.3, 1.0]), np.zeros(4), 0.6, "flight")
    t_td = traj.events_of("touchdown")[0].t
    labels = sub_phase_labels(traj, [(0.0, "liftoff"), (t_td, "phase_a")])
    assert set(labels[traj.t < t_td]) == {"flight"}
    assert set(labels[(traj.t > t_td) & (traj.phase == "stance")]) == {"phase_a"}
